# Paper 000, section 5: does sigma pick the network architecture that drives best? The
# driving world of study=driving (shared cached drives), one network per architecture
# of the grids. Every value is the schema's default (studies/driving/model_selection.py).
defaults:
  - /schema/study@_here_: model_selection
  - optional /scale/driving_world@_here_: ${scale}
  - optional /scale/model_selection@_here_: ${scale}
  - _self_

name: model_selection
