"""hmmskill: hidden Markov models of human skill (papers 000 and 001).

The top-level names are the estimators, the two forms of paper 000's stochastic
similarity, and the two-sample test that asks whether two sets of recordings come from
one process; every submodule (``hmmskill.similarity``, ``hmmskill.encoding``, ...)
keeps its own name, which no function shadows.
"""

from .encoding import SymbolEncoder
from .hmm import DiscreteHMM
from .similarity import stochastic_similarity, symmetric_similarity
from .streams import StreamEncoder
from .two_sample import similarity_test

__all__ = ["DiscreteHMM", "StreamEncoder", "SymbolEncoder", "similarity_test",
           "stochastic_similarity", "symmetric_similarity"]
