# Sigma beside simpler measures, on processes whose distance from the source is known
# and graded (the toy, the synthetic drivers), and the driving study's learned models.
# Every value is the schema's default (studies/sigma/measures.py).
defaults:
  - /schema/study@_here_: measures
  - optional /scale/driving_world@_here_: ${scale}
  - optional /scale/driving_models@_here_: ${scale}
  - optional /scale/toy_world@toy: ${scale}
  - optional /scale/measures@_here_: ${scale}
  - _self_

name: measures
