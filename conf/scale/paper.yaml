# The papers' sizes, what a person runs to reproduce the results: the schemas' defaults
# (studies/*/: each study's dataclass), so nothing is overridden here.
name: paper
