# Speed, measured side by side in one run: our HMM kernels against hmmlearn, LBG
# against scikit-learn's KMeans (both optional references), and the simulators.
defaults:
  - benchmark_schema
  - _self_

name: benchmark
n_states: 5
n_symbols: 256
n_sequences: ${scale:100,20}
sequence_length: 400
long_length: ${scale:100000,10000}
n_streams: 7
repeats: ${scale:5,2}
lbg_vectors: ${scale:35000,4000}
lbg_dims: 16
lbg_levels: ${scale:256,64}
