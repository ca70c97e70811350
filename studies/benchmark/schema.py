"""The benchmark's settings: which timings run, on what sizes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from hmmskill._estimator import is_int
from hmmskill.topology import TOPOLOGIES

from .._app.config import require, require_positive
from .timing import best_seconds

#: Our implementations: the DiscreteHMM backends. ``numba_parallel`` shows what numba's
#: threads bring, or cost on a busy machine.
OURS = ("numba", "numba_parallel", "numpy")
REFERENCES = ("hmmlearn", "kmeans")
#: The groups of timings, in the order they run: ``study.parts`` picks from these.
PARTS = ("hmm", "kernels", "lbg", "simulators", "two_sample")

@dataclass
class BenchmarkStudy:
    """Speed of the kernels, LBG and the simulators, side by side with references."""

    name: str = "benchmark"
    n_states: int = 5
    kernel_states: list[int] = field(default_factory=lambda: [5, 10, 16, 20, 30, 40, 80])
    topologies: list[str] = field(default_factory=lambda: ["ergodic", "bakis"])
    em_iterations: int = 10
    scaling_lengths: list[int] = field(default_factory=lambda: [100_000, 1_000_000,
                                                                10_000_000])
    sim_drive_minutes: float = 10.0
    sim_operations: int = 10
    n_symbols: int = 256
    n_sequences: int = 100
    sequence_length: int = 400
    long_length: int = 100_000
    n_streams: int = 7
    repeats: int = 5
    min_seconds: float = 0.2  # a timing repeats short calls until they add up to this
    lbg_vectors: int = 35_000
    lbg_dims: int = 16
    lbg_levels: int = 256
    lbg_repeats: int = 3
    lbg_shift_rounds: int = 3
    lbg_final_tol: float = 1e-4
    parts: list[str] = field(default_factory=lambda: list(PARTS))
    #: validate's test at [recordings a set, rows each]: the issue's two cases
    two_sample_sizes: list[list[int]] = field(default_factory=lambda: [[20, 600],
                                                                       [1000, 4000]])

    def __post_init__(self):
        require_positive("study", self, "n_states", "n_symbols", "n_sequences",
                         "sequence_length", "long_length", "n_streams", "repeats",
                         "lbg_vectors", "lbg_dims", "lbg_levels", "lbg_repeats",
                         "sim_drive_minutes", "sim_operations", "em_iterations")
        require(len(self.topologies) > 0 and set(self.topologies) <= set(TOPOLOGIES),
                "study.topologies", self.topologies, f"a non-empty list from {TOPOLOGIES}")
        require(len(self.kernel_states) > 0 and all(is_int(n) and n >= 1
                                                    for n in self.kernel_states),
                "study.kernel_states", self.kernel_states, "a non-empty list of ints >= 1")
        require(all(n >= 2 for n in self.scaling_lengths), "study.scaling_lengths",
                self.scaling_lengths, "lengths >= 2")
        require(self.sequence_length >= 2, "study.sequence_length", self.sequence_length,
                ">= 2 (a sequence needs a transition)")
        require(self.lbg_dims >= 2, "study.lbg_dims", self.lbg_dims,
                ">= 2 (the spectra's window length)")
        require(self.lbg_levels <= self.lbg_vectors, "study.lbg_levels", self.lbg_levels,
                f"<= lbg_vectors ({self.lbg_vectors})")
        require(self.lbg_final_tol >= 0, "study.lbg_final_tol", self.lbg_final_tol, ">= 0")
        require(self.lbg_shift_rounds >= 0, "study.lbg_shift_rounds", self.lbg_shift_rounds,
                ">= 0")
        require(len(self.parts) > 0 and set(self.parts) <= set(PARTS), "study.parts",
                self.parts, f"a non-empty list from {PARTS}")
        require(self.min_seconds >= 0, "study.min_seconds", self.min_seconds, ">= 0")
        require(all(len(s) == 2 and s[0] >= 8 and s[1] >= 64 for s in self.two_sample_sizes),
                "study.two_sample_sizes", self.two_sample_sizes,
                "a list of [recordings >= 8, rows >= 64] pairs")

    def timed(self, fn: Callable[[], object], repeats: int | None = None, **kwargs):
        """``best_seconds`` of ``fn`` with this study's ``repeats`` and ``min_seconds``."""
        return best_seconds(fn, self.repeats if repeats is None else repeats,
                            min_total=self.min_seconds, **kwargs)
