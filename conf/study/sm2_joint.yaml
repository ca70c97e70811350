# Paper 001 section 5, experiment 2: joint space, seven streams, one codebook per joint (Figure 9).
# The simulated operations are shared (cached) by the three sm2 studies when their data
# settings agree. Every value is the schema's default (studies/sm2/schema.py).
defaults:
  - /schema/study@_here_: sm2_joint
  - optional /scale/sm2@_here_: ${scale}
  - _self_

name: sm2_joint
