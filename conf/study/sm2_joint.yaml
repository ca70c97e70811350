# Paper 001 section 5, experiment 2: joint space, seven streams, one codebook per joint (Figure 9).
# The simulated operations are shared (cached) by the three sm2 studies when these
# data settings agree.
defaults:
  - /schema/study@_here_: sm2_joint
  - _self_

name: sm2_joint
n_operations: ${scale:100,14}    # paper: 100 operations by one operator
quality_mix: [0.6, 0.2, 0.2]     # smooth, sluggish, mistaken (simulated operator)
max_duration: 90.0               # s, a bound on one simulated operation
encoder:
  window: 16                     # 16-point Hamming windows (400 ms at 40 Hz) ...
  hop: 8                         # ... every 8 points (200 ms)
  spectrum: amplitude            # the 16 FFT amplitudes as one vector
  fft_mode: twosided
  layout: streams
  n_levels: ${scale:256,32}       # LBG codebook of 256 (per joint in joint space)
hmm:
  n_states: 5
  topology: bakis                # each state to itself or the next one or two
  max_jump: 2
  n_iter: ${scale:15,8}
  floor: 1.0e-4                  # paper: a floor between 1e-4 and 1e-5
rank_by: total                   # total log P(O|lambda), as the paper; or per_symbol
converge_fraction: 0.01
online_batch: 1                  # operations per online update
online_every: ${scale:10,2}      # rank all after every this many arrivals
monitor_quantile: 0.02           # threshold: this quantile of training increments
monitor_tolerance: 1.0           # s after a mistake's onset a flag may come
