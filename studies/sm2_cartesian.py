"""Paper 001, experiment 1: Cartesian Z position, a one-stream HMM (Figures 7 and 8)."""

from dataclasses import dataclass

from .sm2 import Sm2Study, blueprint, run  # noqa: F401  (the study's entry points)


@dataclass
class Sm2Cartesian(Sm2Study):
    """Z position of the tool, one codebook of 256, B is 256 x 5, 15 iterations."""

    SPACE = "cartesian"
    FIGURE = 8
    PAPER = {"best": 95, "worst": 60}

    name: str = "sm2_cartesian"


SCHEMA = Sm2Cartesian
