n_boot: 100
n_states_grid: [3, 5]
n_levels_grid: [8, 16]
window_grid: [16, 32]
subsequence_grid: [40, 0]
toy_subsequence_grid: [40, 0]
training_fraction_grid: [0.5, 1.0]
n_inits: 2
