# The HMM kernels against hmmlearn, LBG against k-means, the simulators against the
# clock, each beside the machine's measured limit. Every value is the schema's default
# (studies/benchmark/study.py).
defaults:
  - /schema/study@_here_: benchmark
  - optional /scale/benchmark@_here_: ${scale}
  - _self_

name: benchmark
