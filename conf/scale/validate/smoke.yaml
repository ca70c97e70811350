hmm:
  n_iter: 15
n_boot: 200
