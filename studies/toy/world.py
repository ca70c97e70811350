"""The toy system of paper 000, section 2.1 under a stochastic input: its settings and
its inputs, drawn from named streams, so that a seed gives the same inputs to
``study=toy`` and to the sigma studies that judge sigma on it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from hmmskill.worlds import difference as toy

from .._app.config import (
    EncoderConfig,
    HMMConfig,
    check_model,
    require,
    require_positive,
)
from .._app.run import RunContext


@dataclass
class ToyWorld:
    """The toy system under a stochastic input: ``study=toy``'s settings, and the
    ``toy`` block of the sigma studies.

    n_runs stochastic runs of run_steps per process; the AR(1) input x(k) has standard
    deviation input_std and lag-1 correlation input_correlation, the same for every
    process; subsequence: symbols per training subsequence. The encoder takes paper
    000's power spectral coefficients.
    """

    #: where these settings sit in the study's config, for the errors' keys
    PREFIX: ClassVar[str] = "study.toy"

    n_runs: int = 20
    run_steps: int = 2000
    input_std: float = 0.01
    input_correlation: float = 0.5
    subsequence: int = 40
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        spectrum="power", fft_mode="onesided", n_levels=32))
    hmm: HMMConfig = field(default_factory=lambda: HMMConfig(n_iter=30))

    def __post_init__(self):
        key = self.PREFIX
        check_model(self, key)
        require_positive(key, self, "n_runs", "run_steps", "input_std", "subsequence")
        require(0 <= self.input_correlation < 1, f"{key}.input_correlation",
                self.input_correlation, "in [0, 1)")
        require(self.run_steps >= self.encoder.window, f"{key}.run_steps", self.run_steps,
                f">= {key}.encoder.window = {self.encoder.window} (one window a run)")


def toy_inputs(world, ctx: RunContext, purpose: str,
               n_runs: int | None = None) -> np.ndarray:
    """(runs, steps) AR(1) inputs from the named stream ``input/<purpose>``; ``world``:
    a ``ToyWorld`` or ``study=toy``'s settings (the same input fields)."""
    shape = (world.n_runs if n_runs is None else n_runs, world.run_steps)
    return toy.random_input(shape, world.input_std, world.input_correlation,
                            ctx.rng(f"input/{purpose}"))


def as_runs(y: np.ndarray) -> list[np.ndarray]:
    """(runs, steps) outputs as a list of (steps, 1) trajectories."""
    return [row[:, None] for row in y]
