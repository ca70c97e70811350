hmm:
  n_iter: 15
n_boot: 200
test:
  n_permutations: 199
  n_boot: 200
power_repeats: 3
