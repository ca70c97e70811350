# The toy world (studies.toy.world.ToyWorld) at smoke scale
n_runs: 6
run_steps: 600
encoder:
  n_levels: 16
hmm:
  n_iter: 10
