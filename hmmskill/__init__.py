"""hmmskill: hidden Markov models of human skill (papers 000 and 001).

The top-level names are the estimators and the two forms of paper 000's stochastic
similarity; every submodule (``hmmskill.similarity``, ``hmmskill.encoding``, ...)
keeps its own name, which no function shadows.
"""

from .encoding import SymbolEncoder
from .hmm import DiscreteHMM
from .similarity import stochastic_similarity, symmetric_similarity

__all__ = ["DiscreteHMM", "SymbolEncoder", "stochastic_similarity", "symmetric_similarity"]
