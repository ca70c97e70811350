# Paper 000, section 5: does sigma pick the cascade architecture that drives most like
# its driver? A grid of architectures per driver, each trained once on the same
# demonstrations, judged before deployment on the validation roads (sigma) and on the
# driver's validation drives (offline metrics, study.offline), then driven on the same
# test road (fidelity).
defaults:
  - /schema/study@_here_: model_selection
  - /driving@_here_: world         # conf/driving/world.yaml, shared with study=driving
  - _self_

name: model_selection
model_candidates: 1                # one network per architecture: the grid is the choice
prev_states_grid: ${scale:[1,2,5,10],[1,4]}   # replace drivers.*.prev_states ...
hidden_units_grid: ${scale:[5,10,20,30],[2,4]} # ... and drivers.*.hidden_units
