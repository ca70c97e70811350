"""Structured configs: the types and checks of every study's settings.

Each study's YAML file (``conf/study/NAME.yaml``) starts from its schema here, so a key
that does not exist or a value of the wrong type fails when Hydra composes the config,
and the ``__post_init__`` checks (negative sizes, unknown names) fail when the app
converts it, in both cases before any work starts.

Sizes that differ between ``scale=paper`` and ``scale=smoke`` are written in the YAML
as ``${scale:PAPER,SMOKE}``; an override on the command line replaces the pair.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM

SCALES = ("paper", "smoke")


def _by_scale(paper, smoke, *, _root_):
    return smoke if _root_.scale.name == "smoke" else paper


OmegaConf.register_new_resolver("scale", _by_scale, replace=True)


def require(condition: bool, key: str, value, what: str) -> None:
    """Raise a ValueError naming the config key when a check fails."""
    if not condition:
        raise ValueError(f"{key} must be {what}, got {value!r}")


def require_positive(prefix: str, obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        require(value > 0, f"{prefix}.{name}", value, "> 0")


@dataclass
class ScaleConfig:
    name: str = "paper"

    def __post_init__(self):
        require(self.name in SCALES, "scale.name", self.name, f"one of {SCALES}")


@dataclass
class EncoderConfig:
    """Signal to symbols (``hmmskill.encoding.SymbolEncoder``)."""

    window: int = 16
    hop: Optional[int] = None
    spectrum: str = "amplitude"
    fft_mode: str = "twosided"
    layout: str = "joined"
    n_levels: int = 64
    tol: float = 1e-3
    max_iter: int = 100
    split_eps: float = 1e-2

    def __post_init__(self):
        try:
            SymbolEncoder(**asdict(self))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"study.encoder: {exc}") from exc

    def build(self, random_state: int) -> SymbolEncoder:
        return SymbolEncoder(**asdict(self), random_state=random_state)


@dataclass
class HMMConfig:
    """The validating / skill HMM (``hmmskill.hmm.DiscreteHMM``) and its training."""

    n_states: int = 5
    topology: str = "bakis"
    max_jump: int = 2
    n_iter: int = 15
    floor: float = 1e-4
    tol: Optional[float] = None
    backend: str = "numba"

    def __post_init__(self):
        try:
            DiscreteHMM(self.n_states, 2, self.topology, self.max_jump, backend=self.backend)
        except ValueError as exc:
            raise ValueError(f"study.hmm: {exc}") from exc
        require_positive("study.hmm", self, "n_iter")
        require(0 <= self.floor < 1, "study.hmm.floor", self.floor, "in [0, 1)")

    def build(self, n_symbols, random_state: int) -> DiscreteHMM:
        return DiscreteHMM(self.n_states, n_symbols, self.topology, self.max_jump,
                           random_state=random_state, backend=self.backend)

    def fit(self, model: DiscreteHMM, sequences, **kwargs) -> DiscreteHMM:
        return model.fit(sequences, n_iter=self.n_iter, tol=self.tol, floor=self.floor,
                         **kwargs)


@dataclass
class ToyStudy:
    """Paper 000 section 2.1: Table 1, Figure 1, and sigma under a stochastic input."""

    name: str = "toy"
    fig1_steps: int = 300
    n_runs: int = 20
    run_steps: int = 2000
    input_std: float = 0.01
    input_correlation: float = 0.5
    subsequence: int = 40
    n_boot: int = 1000
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(n_levels=32))
    hmm: HMMConfig = field(default_factory=HMMConfig)

    def __post_init__(self):
        require_positive("study", self, "fig1_steps", "n_runs", "run_steps", "input_std",
                         "subsequence", "n_boot")
        require(0 <= self.input_correlation < 1, "study.input_correlation",
                self.input_correlation, "in [0, 1)")


@dataclass
class BenchmarkStudy:
    """Speed of the kernels, LBG and the simulators, side by side with references."""

    name: str = "benchmark"
    n_states: int = 5
    n_symbols: int = 256
    n_sequences: int = 100
    sequence_length: int = 400
    long_length: int = 100_000
    n_streams: int = 7
    repeats: int = 5
    lbg_vectors: int = 35_000
    lbg_dims: int = 16
    lbg_levels: int = 256

    def __post_init__(self):
        require_positive("study", self, "n_states", "n_symbols", "n_sequences",
                         "sequence_length", "long_length", "n_streams", "repeats",
                         "lbg_vectors", "lbg_dims", "lbg_levels")


@dataclass
class Config:
    study: Any = MISSING
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    seed: int = 0
    cache_dir: str = "outputs/cache"
    use_cache: bool = True


#: study name -> (schema, module that runs it)
SCHEMAS: dict[str, type] = {"toy": ToyStudy, "benchmark": BenchmarkStudy}


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    for name, schema in SCHEMAS.items():
        cs.store(group="study", name=f"{name}_schema", node=schema)
