"""The toy system of paper 000, section 2.1 under a stochastic input: its settings and
its inputs, drawn from named streams, so that a seed gives the same inputs to
``study=toy`` and to the sigma studies that judge sigma on it."""

from __future__ import annotations

from dataclasses import dataclass, field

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
    """The toy system under a stochastic input (``study=toy``'s settings)."""

    n_runs: int = 20
    run_steps: int = 2000
    input_std: float = 0.01
    input_correlation: float = 0.5
    subsequence: int = 40
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        spectrum="power", fft_mode="onesided", n_levels=32))
    hmm: HMMConfig = field(default_factory=HMMConfig)

    def __post_init__(self):
        check_model(self, "study.toy")
        require_positive("study.toy", self, "n_runs", "run_steps", "input_std", "subsequence")
        require(0 <= self.input_correlation < 1, "study.toy.input_correlation",
                self.input_correlation, "in [0, 1)")
        require(self.run_steps >= self.encoder.window, "study.toy.run_steps", self.run_steps,
                f">= study.toy.encoder.window = {self.encoder.window} (one window a run)")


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
