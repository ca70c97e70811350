"""hmmskill: hidden Markov models of human skill (papers 000 and 001)."""
