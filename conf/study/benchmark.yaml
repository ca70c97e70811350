# Speed, measured side by side in one run: our HMM kernels against hmmlearn, LBG
# against scikit-learn's KMeans (both optional references), and the simulators.
defaults:
  - /schema/study@_here_: benchmark
  - _self_

name: benchmark
n_states: 5
kernel_states: ${scale:[5,10,16,20,30,40,80],[2,4]}  # generated against generic kernels
topologies: [ergodic, bakis]     # both cases of every timing (bakis: the papers' model)
em_iterations: 10                # Baum-Welch iterations a timed fit runs
n_symbols: 256
n_sequences: ${scale:100,20}     # the batch case: many short sequences ...
sequence_length: 400             # ... of this many symbols
long_length: ${scale:100000,10000}  # the long case: one sequence
scaling_lengths: ${scale:[100000,1000000,10000000],[10000,100000]}  # scoring, linear time?
n_streams: 7                     # paper 001's joint space: one stream per joint
repeats: ${scale:5,2}            # timings are the best of this many calls
min_seconds: ${scale:0.2,0.02}   # ... repeated until they add up to this many seconds
lbg_vectors: ${scale:35000,4000}
lbg_dims: 16                     # paper 001: 16 FFT amplitudes per window
lbg_levels: ${scale:256,64}
lbg_repeats: ${scale:3,1}
lbg_shift_rounds: 3              # LBG refined, benchmarked beside its defaults: shift rounds
lbg_final_tol: 1.0e-4            # ... then Lloyd to this tolerance (LBG's final_tol)
parts: [hmm, kernels, lbg, simulators]  # which timings run; [lbg]: the LBG comparison alone
sim_drive_minutes: ${scale:10.0,0.5}  # simulated driving timed against the clock
sim_operations: ${scale:10,2}          # SM^2 operations timed against the clock
