"""hmmskill: hidden Markov models of human skill (papers 000 and 001)."""

from .encoding import SymbolEncoder
from .hmm import DiscreteHMM
from .similarity import similarity, symmetric_similarity

__all__ = ["DiscreteHMM", "SymbolEncoder", "similarity", "symmetric_similarity"]
