hmm:
  n_iter: 10
