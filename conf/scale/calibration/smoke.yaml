families: [reaches, toy, stan]
set_size: 4
pool_size: 10
null_comparisons: 3
power_comparisons: 1
drive_seconds: 4.0
baseline_permutations: 19
test:
  n_permutations: 99
  n_boot: 50
