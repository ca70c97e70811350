"""The settings of ``hmmskill.two_sample.similarity_test`` as a study sees them: the
test of ``study=validate`` and the one ``study=calibration`` measures, one type for
both, its defaults the library's (``hmmskill.streams``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional

from hmmskill.hmm import DiscreteHMM
from hmmskill.streams import (
    DEFAULT_FEATURES,
    DEFAULT_LEVELS,
    DEFAULT_WINDOWS,
    StreamEncoder,
)
import pandas as pd

from hmmskill.two_sample import TwoSampleResult, power_on_source, similarity_test

from .config import EncoderConfig, HMMConfig, require, require_positive

ENCODINGS = ("streams", "paper")
#: the test's power on a source, as validate measures it by default: rounds, the most
#: recordings a half, and permutations a test (a p-value to 0.005 decides alpha 0.05)
POWER_REPEATS, POWER_HALF, POWER_PERMUTATIONS = 10, 50, 199


@dataclass
class StreamEncoderConfig:
    """``hmmskill.streams.StreamEncoder``'s settings (the seed is the test's)."""

    window: int = 16
    hop: Optional[int] = None
    windows: Dict[str, int] = field(default_factory=lambda: dict(DEFAULT_WINDOWS))
    features: List[str] = field(default_factory=lambda: list(DEFAULT_FEATURES))
    n_levels: Dict[str, int] = field(default_factory=lambda: dict(DEFAULT_LEVELS))
    max_windows: int = 50_000

    def __post_init__(self):
        try:
            self.build()
        except ValueError as exc:
            raise ValueError(f"study.test.encoder: {exc}") from exc

    def build(self, random_state=None) -> StreamEncoder:
        return StreamEncoder(window=self.window, hop=self.hop, windows=dict(self.windows),
                             features=tuple(self.features),
                             n_levels=dict(self.n_levels), max_windows=self.max_windows,
                             random_state=random_state)


@dataclass
class TestConfig:
    """The two-sample test: ``encoding`` "streams" (``encoder``, ``hmm``: the settings
    chosen on the development generator) or "paper" (the study's own paper-000
    encoder and left-right HMM, as an option); ``train_fraction`` of each set's
    recordings fit the HMMs, the rest are scored and permuted ``n_permutations``
    times; ``subsequence`` symbols per HMM sequence (0: whole recordings)."""

    encoding: str = "streams"
    encoder: StreamEncoderConfig = field(default_factory=StreamEncoderConfig)
    hmm: HMMConfig = field(default_factory=lambda: HMMConfig(topology="ergodic", n_iter=30))
    subsequence: int = 40
    train_fraction: float = 0.4
    n_permutations: int = 999
    n_boot: int = 1000

    def __post_init__(self):
        require(self.encoding in ENCODINGS, "study.test.encoding", self.encoding,
                f"one of {ENCODINGS}")
        require(0 < self.train_fraction < 1, "study.test.train_fraction",
                self.train_fraction, "in (0, 1)")
        require(self.subsequence >= 0, "study.test.subsequence", self.subsequence,
                ">= 1, or 0 for whole recordings")
        require_positive("study.test", self, "n_permutations", "n_boot")

    def longest_window(self, paper: EncoderConfig) -> int:
        """The longest window in samples of the encoding in use: a recording's least."""
        if self.encoding == "paper":
            return paper.window
        return max([self.encoder.window, *dict(self.encoder.windows).values()])

    def run(self, source: list, other: list, seed: int, paper: EncoderConfig | None = None,
            paper_hmm: HMMConfig | None = None, n_permutations: int | None = None,
            confidence: float = 0.95) -> TwoSampleResult:
        """``similarity_test`` of two lists of (t, d) arrays with these settings;
        ``paper`` and ``paper_hmm``: the study's encoder and HMM, for "paper"."""
        if self.encoding == "streams":
            encoder, hmm = self.encoder.build(), self.hmm
        else:
            encoder, hmm = paper.build(), paper_hmm
        model = DiscreteHMM(hmm.n_states, None, hmm.topology, hmm.max_jump,
                            backend=hmm.backend)
        return similarity_test(
            source, other, encoder, model, subsequence=self.subsequence,
            train_fraction=self.train_fraction,
            n_permutations=n_permutations or self.n_permutations, n_boot=self.n_boot,
            confidence=confidence, random_state=seed,
            fit_params={"n_iter": hmm.n_iter, "tol": hmm.tol, "floor": hmm.floor})

    def power(self, source: list, seed: int, rate: float | None,
              paper: EncoderConfig | None = None, paper_hmm: HMMConfig | None = None,
              alpha: float = 0.05, repeats: int = POWER_REPEATS,
              max_half: int = POWER_HALF) -> pd.DataFrame:
        """``power_on_source`` of this test (``POWER_PERMUTATIONS`` a test)."""
        return power_on_source(
            source, lambda a, b, s: self.run(a, b, s, paper, paper_hmm,
                                             n_permutations=POWER_PERMUTATIONS),
            rate=rate, repeats=repeats, alpha=alpha, max_half=max_half, random_state=seed)


__all__ = ["POWER_HALF", "POWER_REPEATS", "StreamEncoderConfig", "TestConfig"]
