# The papers' sizes: what a person runs to reproduce the results.
name: paper
