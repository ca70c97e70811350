# Every study in well under a minute on 2 cores: what tests and CI run.
name: smoke
