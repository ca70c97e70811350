# The two subjects' models at smoke scale (study=driving and the sigma studies, which
# reuse its cached models)
drivers:
  oliver:
    hidden_units: 4
  stan:
    hidden_units: 4
model_candidates: 2
