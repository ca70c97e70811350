n_boot: 200
coverage_runs: 2
coverage_development: 1
coverage_fresh_runs: 6
