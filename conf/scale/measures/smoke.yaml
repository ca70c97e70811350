driver_levels:
  reaction_delay: [0.0, 0.2, 0.4]
  steering_gain: []
  preview: [1.0, 0.8, 0.6]
graded_drivers: [stan]
toy_heldout_runs: 3
heldout_pieces: 2
jr_sequences: 10
