# How sigma's answer depends on the choices paper 000 leaves open: one choice at a time
# around the paper's setting, on the driving world (cached drives and models, shared
# with study=driving) and on the toy. Every value is the schema's default
# (studies/sigma/sensitivity.py).
defaults:
  - /schema/study@_here_: sensitivity
  - optional /scale/driving_world@_here_: ${scale}
  - optional /scale/driving_models@_here_: ${scale}
  - optional /scale/toy_world@toy: ${scale}
  - optional /scale/sensitivity@_here_: ${scale}
  - _self_

name: sensitivity
