# @package _global_
# Paper 000 on your own files: sigma of each comparison set against the source set.
#   hmmskill study=validate data.source='demos/*.csv' \
#       +data.compare.policy='rollouts/*.csv' +data.compare.other='other/*.csv'
# Comparison sets are named by you, so each is added with a leading + (Hydra's "new
# key"). The default source is the demos of `python -m hmmskill.examples examples`.
defaults:
  - /schema/study@study: validate
  - /schema/data@data: validate
  - _self_

data:
  source: examples/demos/*.csv    # a glob, a folder, a file or a list of them
  compare: {}                     # name -> spec, added as +data.compare.NAME=SPEC
  columns: null                   # signals by name; null: all but the time column
  time_column: time               # null if the files have none
  rate_tolerance: 1.0e-3          # time steps may deviate this much (relative)
  skip_short: false               # true: skip files shorter than one window
study:
  name: validate
  encoder:
    window: 16                      # samples per Hamming window; hop: window / 2
    spectrum: power                 # paper 000: power spectral coefficients
    fft_mode: onesided
    layout: joined                  # joined (one codebook, paper 000) or streams
    n_levels: 16                    # codebook size (paper 000: 64, for far more data)
  hmm:
    n_states: 5                     # paper 000, section 4.1: 5-state left-right
    topology: bakis
    n_iter: ${scale:30,15}
    floor: 1.0e-4
  subsequence: 40                   # symbols per HMM training sequence; null: whole files
  n_boot: ${scale:1000,200}
  confidence: 0.95
  symbols_per_parameter: 10         # warn below this many training symbols per parameter
  heldout: true                     # also sigma of half the source under the other half
  record_trajectories: 5            # per set, into recording.rrd
