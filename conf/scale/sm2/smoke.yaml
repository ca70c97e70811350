# The three SM^2 studies (studies.sm2.schema.Sm2Study) at smoke scale
n_operations: 14
encoder:
  n_levels: 32
hmm:
  n_iter: 8
length_strata: 2
online_every: 2
budget:
  levels: [2, 4, 8, 16]
