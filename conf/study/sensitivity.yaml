# Issue 11: how sigma's answer depends on the choices paper 000 leaves open. One choice
# at a time around the paper's setting, on the driving world (cached drives and models,
# shared with study=driving) and on the toy (study=toy's stochastic set-up).
defaults:
  - /schema/study@_here_: sensitivity
  - /driving@_here_: world         # conf/driving/world.yaml: the same drives and models
  - _self_

name: sensitivity
drivers:                           # as study=driving, so its cached models are reused
  oliver:
    hidden_units: ${scale:32,4}
    prev_states: 10
  stan:
    hidden_units: ${scale:30,4}
    prev_states: 2
n_boot: ${scale:1000,100}
bootstrap_block: null              # subsequences per bootstrap block; null: round(n^(1/3)), 1: independent
n_states_grid: ${scale:[3,5,8],[3,5]}
n_levels_grid: ${scale:[16,32,64,128],[8,16]}
window_grid: ${scale:[8,16,32],[16,32]}
subsequence_grid: ${scale:[50,100,200,0],[40,0]}    # 0: each drive whole (one sequence)
toy_subsequence_grid: ${scale:[20,40,80,0],[40,0]}  # 0: each toy run whole
training_fraction_grid: ${scale:[0.25,0.5,1.0],[0.5,1.0]}  # first share of each recording
n_inits: ${scale:5,2}              # random starts of the HMMs (start 0: the studies' own seed)
learned_models: true               # false: drives only (no cascade training)
toy:                               # as study=toy
  n_runs: ${scale:20,6}
  run_steps: ${scale:2000,600}
  input_std: 0.01
  input_correlation: 0.5
  subsequence: 40
  encoder:
    window: 16
    spectrum: power
    fft_mode: onesided
    layout: joined
    n_levels: ${scale:32,16}
  hmm:
    n_states: 5
    topology: bakis
    n_iter: ${scale:30,10}
    floor: 1.0e-4
