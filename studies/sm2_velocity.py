"""Paper 001, experiment 3: Cartesian Z velocity, a one-stream HMM (Figure 10)."""

from dataclasses import dataclass, field

from .config import HMMConfig
from .sm2 import Sm2Study, blueprint, run  # noqa: F401  (the study's entry points)
from .sm2.schema import MonitorConfig


@dataclass
class Sm2Velocity(Sm2Study):
    """Z velocity of the tool, one codebook of 256, B is 256 x 5, 12 iterations."""

    SPACE = "velocity"
    FIGURE = 10
    PAPER = {"best": 49, "worst": 4}

    name: str = "sm2_velocity"
    monitor: MonitorConfig = field(
        default_factory=lambda: MonitorConfig(encoding="relative_waveform"))
    hmm: HMMConfig = field(default_factory=lambda: HMMConfig(n_iter=12))


SCHEMA = Sm2Velocity
