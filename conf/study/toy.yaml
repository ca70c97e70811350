# Paper 000, section 2.1: the toy difference equation (Table 1, Figure 1), plus the
# stochastic similarity that the paper argues for but does not measure. Every value is
# the schema's default (studies/toy/study.py: ToyStudy); hmmskill study=toy --cfg job
# prints them.
defaults:
  - /schema/study@_here_: toy
  - optional /scale/toy_world@_here_: ${scale}
  - optional /scale/toy@_here_: ${scale}
  - _self_

name: toy
