"""Paper 000, section 2.1: the toy difference equation where RMS error misleads (Table 1,
Figure 1) and sigma does not; ``world`` holds its stochastic set-up."""
