# Paper 001 section 5, experiment 1: Cartesian Z position, one stream (Figures 7, 8).
# The simulated operations are shared (cached) by the three sm2 studies when their data
# settings agree. Every value is the schema's default (studies/sm2/schema.py).
defaults:
  - /schema/study@_here_: sm2_cartesian
  - optional /scale/sm2@_here_: ${scale}
  - _self_

name: sm2_cartesian
