kernel_states: [2, 4]
n_sequences: 20
long_length: 10000
scaling_lengths: [10000, 100000]
repeats: 2
min_seconds: 0.02
lbg_vectors: 4000
lbg_levels: 64
lbg_repeats: 1
sim_drive_minutes: 0.5
sim_operations: 2
two_sample_sizes: [[8, 200]]
