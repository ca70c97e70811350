"""Paper 001, experiment 2: the seven joint angles, a 7-stream HMM (Figure 9)."""

from dataclasses import dataclass, field

from .config import EncoderConfig
from .sm2 import Sm2Study, blueprint, run  # noqa: F401  (the study's entry points)
from .sm2.schema import MonitorConfig, SluggishConfig


@dataclass
class Sm2Joint(Sm2Study):
    """Seven streams, one codebook of 256 per joint, seven 256 x 5 output matrices whose
    product is the emission (Eqs. 10, 14, 15), 15 iterations."""

    SPACE = "joint"
    FIGURE = 9
    PAPER = {"best": 77, "worst": 4}

    name: str = "sm2_joint"
    monitor: MonitorConfig = field(default_factory=lambda: MonitorConfig(encoding="waveform"))
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        window=16, hop=8, spectrum="amplitude", fft_mode="twosided", layout="streams",
        n_levels=256))
    sluggish: SluggishConfig = field(default_factory=lambda: SluggishConfig(enabled=False))


SCHEMA = Sm2Joint
