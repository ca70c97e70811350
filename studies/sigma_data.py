"""What the studies of sigma share: their data and its symbols.

``study=sensitivity`` and ``study=measures`` both judge sigma on the driving world of
``studies/driving_data.py`` (its cached source drives and learned models) and on the
toy system of paper 000, section 2.1, whose own study (``study=toy``) builds its
symbols and HMMs with the same functions. This module gives them:

- ``ToyWorld``: the toy's stochastic set-up (the settings of ``study=toy``), and
  ``toy_inputs``, drawn from named streams (``study=toy`` draws its own with it, so
  that a seed gives the same inputs there and here);
- ``graded_drive``: a synthetic driver changed by a known amount
  (``hmmskill.worlds.graded``) on the road of the learned models' test drive, cached
  like the driving study's drives;
- ``encode``, ``pieces_of``, ``train_hmm``: trajectories to symbols to subsequences to
  a validating HMM, with every setting given (the sensitivity study varies them);
  ``recording_of``: which recording each subsequence came from;
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field

import numpy as np

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.similarity import split_subsequences
from hmmskill.worlds import difference as toy
from hmmskill.worlds.driving import DriveLog, Road, drive, make_driver
from hmmskill.worlds.graded import driver_variant

from .app import RunContext
from .config import EncoderConfig, HMMConfig, check_model, require, require_positive
from .driving_data import DRIVE_CODE, DrivingSettings

log = logging.getLogger(__name__)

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


def graded_drive(settings: DrivingSettings, ctx: RunContext, name: str, family: str,
                 level: float, rerun: bool = False) -> DriveLog:
    """Subject ``name`` changed by ``level`` of ``family``, ``drive_minutes`` on the road
    of its model's test drive, from the same start as its reference drive there (same
    road and drive seeds): at the unchanged level it is that drive, and a paired RMS
    against it compares the same curves. ``rerun``: another drive seed (other motor
    noise and start) on the same road."""
    params = driver_variant(settings.drivers[name].params.build(), family, level)
    road_seed = ctx.seed_for(f"road/{name}_model")
    drive_seed = ctx.seed_for(f"drive/{name}_model" + ("/rerun" if rerun else ""))
    key = {**settings._drive_key(), "driver": asdict(params), "road_seed": road_seed,
           "drive_seed": drive_seed, "n_steps": settings.n_steps}

    def make():
        log.info("graded drive: %s, %s %g ...", name, family, level)
        result = drive(Road.random(settings.road.build(), road_seed), make_driver(params),
                       settings.n_steps, drive_seed, car=settings.car.build(),
                       task=settings.task.build())
        return result.to_arrays()

    return DriveLog.from_arrays(ctx.cache.get_or_make("graded_drive", key, make,
                                                      code=DRIVE_CODE))


def encode(config: EncoderConfig, sets: dict[str, list[np.ndarray]],
           codebook_sets: tuple[str, ...], seed: int) -> tuple[SymbolEncoder, dict]:
    """The encoder fitted on ``codebook_sets``'s trajectories, and every set's symbols."""
    encoder = config.build(random_state=seed)
    encoder.fit([x for name in codebook_sets for x in sets[name]])
    return encoder, {name: encoder.transform(runs) for name, runs in sets.items()}


def pieces_of(sequences: list[np.ndarray], length: int) -> list[np.ndarray]:
    """Each sequence cut into subsequences of ``length`` (0: each sequence whole)."""
    if length == 0:
        return list(sequences)
    return [p for s in sequences for p in split_subsequences(s, length)]


def recording_of(sequences: list[np.ndarray], length: int) -> np.ndarray:
    """The index of the sequence that each piece of ``pieces_of(sequences, length)``
    came from: the recordings that a bootstrap resamples whole."""
    counts = [1 if length == 0 else len(split_subsequences(s, length)) for s in sequences]
    return np.repeat(np.arange(len(sequences)), counts)


def train_hmm(config: HMMConfig, n_symbols: int, pieces: list[np.ndarray], seed: int,
              what: str = "") -> DiscreteHMM:
    """A validating HMM of ``config`` trained on ``pieces`` from the seeded start."""
    return config.fit(config.build(n_symbols, seed), pieces, what=what)

