prev_states_grid: [1, 4]
hidden_units_grid: [2, 4]
