# Paper 001 section 5, experiment 3: Cartesian Z velocity, one stream (Figure 10).
# The simulated operations are shared (cached) by the three sm2 studies when their data
# settings agree. Every value is the schema's default (studies/sm2/schema.py).
defaults:
  - /schema/study@_here_: sm2_velocity
  - optional /scale/sm2@_here_: ${scale}
  - _self_

name: sm2_velocity
