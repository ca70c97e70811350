"""``study=benchmark``: the HMM kernels against hmmlearn, LBG against k-means, the
simulators' speed, each beside the machine's measured limit (``machine``)."""
