# Paper 000, section 2.1: the toy difference equation (Table 1, Figure 1), plus the
# stochastic similarity that the paper argues for but does not measure.
defaults:
  - /schema/study@_here_: toy
  - _self_

name: toy
fig1_steps: 300            # Figure 1's axis
n_runs: ${scale:20,6}      # stochastic runs per process
run_steps: ${scale:2000,600}
input_std: 0.01            # AR(1) input x(k): standard deviation ...
input_correlation: 0.5     # ... and lag-1 correlation, the same for every process
subsequence: 40            # symbols per training subsequence
n_boot: ${scale:1000,200}
bootstrap_block: null      # subsequences per bootstrap block; null: round(n^(1/3)), 1: independent
coverage_runs: ${scale:0,2}         # replications of the whole toy for interval coverage
                                    # (0: off; README: 100 of them, about 10-15 min)
coverage_development: ${scale:0,1}  # the first ones chose bootstrap_block; the rest held out
coverage_fresh_runs: ${scale:200,6} # fresh runs a side for the sigma the interval estimates
encoder:
  window: 16
  spectrum: power          # paper 000: power spectral coefficients
  fft_mode: onesided
  layout: joined
  n_levels: ${scale:32,16}
hmm:
  n_states: 5
  topology: bakis
  n_iter: ${scale:30,10}
  floor: 1.0e-4
