# @package _global_
# Paper 001 on your own files: rank recorded operations by most likely performance.
#   hmmskill study=rank data.source='operations/*.csv' \
#       data.labels=labels.csv 'data.good=[smooth]'
# The default source is the operations of `python -m hmmskill.examples examples`.
defaults:
  - /schema/study@study: rank
  - /schema/data@data: rank
  - _self_

data:
  source: examples/operations/*.csv   # one file per operation
  columns: null                       # by name, e.g. [z] (paper 001's experiment 1)
  time_column: time
  rate_tolerance: 1.0e-3
  skip_short: false
  labels: null                        # a CSV of trajectory,label for the AUC
  good: [good]                        # the label values that count as good
study:
  name: rank
  encoder:
    window: 16                          # paper 001: 16 points (400 ms at 40 Hz) ...
    spectrum: amplitude                 # ... FFT amplitudes, 16 of them
    fft_mode: twosided
    layout: joined                      # streams: one codebook per column (joint space)
    n_levels: 32                        # paper 001: 256, for 100 operations
  hmm:
    n_states: 5                         # paper 001: 5-state Bakis
    topology: bakis
    max_jump: 2
    n_iter: ${scale:15,10}              # paper 001: 15 iterations
    floor: 1.0e-4
  rank_by: total                        # total (the paper's P(O|lambda)) or per_symbol
  symbols_per_parameter: 10
  record_each_end: 3                    # best and worst operations into recording.rrd
