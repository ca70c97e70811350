# Paper 001 section 5, experiment 3: Cartesian Z velocity, one stream (Figure 10).
# The simulated operations are shared (cached) by the three sm2 studies when these
# data settings agree.
defaults:
  - /schema/study@_here_: sm2_velocity
  - _self_

name: sm2_velocity
n_operations: ${scale:100,14}    # paper: 100 operations by one operator
quality_mix: [0.6, 0.2, 0.2]     # smooth, sluggish, mistaken (simulated operator)
max_duration: 90.0               # s, a bound on one simulated operation
encoder:
  window: 16                     # 16-point Hamming windows (400 ms at 40 Hz) ...
  hop: 8                         # ... every 8 points (200 ms)
  spectrum: amplitude            # the 16 FFT amplitudes as one vector
  fft_mode: twosided
  layout: joined
  n_levels: ${scale:256,32}       # LBG codebook of 256 (per joint in joint space)
hmm:
  n_states: 5
  topology: bakis                # each state to itself or the next one or two
  max_jump: 2
  n_iter: ${scale:12,8}
  floor: 1.0e-4                  # paper: a floor between 1e-4 and 1e-5
rank_by: total                   # total log P(O|lambda), as the paper; or per_symbol
length_strata: ${scale:5,2}      # strata of similar length for auc/length_controlled
converge_fraction: 0.01
online_batch: 1                  # operations per online update
online_every: ${scale:10,2}      # rank all after every this many arrivals
monitor:                         # the mistake monitor (hmmskill.monitor.MistakeMonitor)
  folds: 5                       # held out: score fold k, fit on the rest but for ...
                                 # ... fold k+1's smooth ops, which set the thresholds
  n_levels: 64                   # the monitor encoder's codebook (chosen on seeds 0-4)
  encoding: relative_waveform     # the monitor's window feature (chosen on seeds 0-4)
  encodings: [signed, waveform, relative_waveform]   # measured beside study.encoder's
  detector: increment            # the one in monitor/detection_rate (chosen on seeds 0-4)
  compare: [increment, likelihood_ratio, state, state_duration]
  alarm: window                  # the standardized score itself; or cusum
  drift: 1.0                     # CUSUM allowance per window (standardized units)
  alarms_per_minute: 1.0         # label-free budget on the calibration operations
  background_states: 1           # likelihood_ratio's ergodic background (1: frequencies)
  max_substates: 8               # state_duration: longest sub-state chain per state
  tolerance: 1.0                 # s after a mistake's onset an alarm may come
  curve_budgets: [0.25, 0.5, 1.0, 2.0, 4.0]   # alarms/min swept for the curves
  baseline_ridge: 1.0e-3         # shrinkage of the Mahalanobis baseline (no HMM)
budget:                          # paper 000: well under one HMM parameter per symbol
  enabled: true                  # also the model with the codebook the rule allows
  levels: ${scale:[16,32,64,128,256],[2,4,8,16]}   # codebook sizes swept
  symbols_per_parameter: 10.0    # least training symbols (windows) per free parameter
correction:                      # the skill model between operator and arm, in closed loop
  enabled: true
  n_operations: null             # correct the first this many (null: all)
  release_windows: 2             # likely windows in a row that end a substitution
  takeover_time: 0.05            # s, minimum-jerk ramp to the reference on an alarm
  blend_time: 0.2                # s, and back to the operator on release
  max_substitution_time: 2.0     # s; a planted mistake lasts at most about 1 s
  policy: stop                   # while flagged: Z velocity 0 (chosen on seeds 0-4); or reference
sluggish:                        # the pace executor: takes over from a slow operator
  enabled: true
  slack: 0                       # windows past the latest calibration window at a point
  progress_tol: 0.005            # m: two points of the task this near in height are one
  agree_samples: 80              # samples of agreement with the reference that hand back
  agree_tol: 0.05                # agreement: within this share of the command's range
  tracking: 2.0                  # 1/s: pull toward the reference's height while playing
