"""Structured configs: the types and checks of every study's settings.

Each study's YAML file (``conf/study/NAME.yaml``) starts from its schema here, so a key
that does not exist or a value of the wrong type fails when Hydra composes the config,
and the ``__post_init__`` checks (negative sizes, unknown names) fail when the app
converts it, in both cases before any work starts.

One home for every value: a schema's defaults are the paper's study, so the Python
API (``DrivingStudy()``) and the command line (``study=driving``) build the same
config; the YAML only overrides, and only for ``scale=smoke`` (``conf/scale/STUDY/``
and the shared blocks ``conf/scale/WORLD/``).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import asdict, dataclass, field
from typing import Any, Optional

import numpy as np
from omegaconf import MISSING

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.io.progress import progress
from hmmskill.pipeline import SymbolHMM
from hmmskill.spectra import Normalizer, short_time_spectra

SCALES = ("paper", "smoke")


def require(condition: bool, key: str, value, what: str) -> None:
    """Raise a ValueError naming the config key when a check fails."""
    if not condition:
        raise ValueError(f"{key} must be {what}, got {value!r}")


def check_block(key: str, block) -> None:
    """A bootstrap block length (``hmmskill.similarity.bootstrap_log_per_symbol``): an
    int >= 1 (1: subsequences independent), or None for ``round(n ** (1/3))``."""
    require(block is None or block >= 1, key, block,
            "an int >= 1 (1: subsequences independent) or null (round(n^(1/3)))")


def block_text(block: int | None) -> str:
    """A bootstrap block length as the results' notes say it."""
    return "round(n^(1/3))" if block is None else str(block)


def require_list(key: str, values, what: str, ok=lambda v: True) -> None:
    """A non-empty list of distinct values, each finite (numbers) and ``ok``: else a
    ValueError naming the key and the first offending value. A value given twice would
    make a result row twice, so it is refused before any work."""
    values = list(values)
    require(len(values) > 0, key, values, f"a non-empty list of {what}")
    for v in values:
        finite = not isinstance(v, float) or math.isfinite(v)
        require(finite and ok(v), key, values, f"a list of {what} (not {v!r})")
    repeated = sorted({v for v in values if values.count(v) > 1}, key=str)
    require(not repeated, key, values, f"a list of distinct {what} "
            f"({', '.join(map(repr, repeated))} given twice)")


def require_positive(prefix: str, obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        require(value > 0, f"{prefix}.{name}", value, "> 0")


def mirror(spec: type, key: str, module: str, name: str | None = None,
           exclude: tuple[str, ...] = ()) -> type:
    """A structured config with the fields, types and defaults of a library dataclass.

    The library's settings classes (``RoadSpec``, ``DriverParams``, ...) are frozen,
    which Hydra cannot override; the mirror is mutable, typed the same (tuples become
    lists), and checks itself on conversion by building the library object, so its
    errors name ``key``. ``build()`` gives the library object, ``of(obj)`` the config of
    one.
    """
    hints = typing.get_type_hints(spec)
    fields = []
    for f in dataclasses.fields(spec):
        if f.name in exclude:
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if isinstance(default, (tuple, list, dict)):
            made = dataclasses.field(default_factory=lambda d=default: (
                list if isinstance(d, tuple) else type(d))(d))
        else:
            made = dataclasses.field(default=default)
        fields.append((f.name, hints[f.name], made))

    def build(self, **extra):
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in asdict(self).items()}
        return spec(**values, **extra)

    def post_init(self):
        try:
            build(self)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{key}: {exc}") from exc

    def of(cls, obj, **changes):
        """The config of a library object, with ``changes``."""
        values = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(obj).items()
                  if k not in exclude}
        return cls(**{**values, **changes})

    cls = dataclasses.make_dataclass(
        name or f"{spec.__name__}Config", fields,
        namespace={"build": build, "of": classmethod(of), "__post_init__": post_init,
                   "__doc__": f"Structured config of {spec.__module__}.{spec.__name__}."})
    cls.__module__ = module
    return cls


@dataclass
class ScaleConfig:
    name: str = "paper"

    def __post_init__(self):
        require(self.name in SCALES, "scale.name", self.name, f"one of {SCALES}")


#: Signal to symbols: every ``hmmskill.encoding.SymbolEncoder`` setting but the seed.
EncoderConfig = mirror(SymbolEncoder, "study.encoder", __name__, name="EncoderConfig",
                       exclude=("random_state",))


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

    def fit(self, model, data, callback=None, what: str = "", **kwargs):
        """Baum-Welch with these settings, a progress bar per iteration on a terminal:
        a ``DiscreteHMM`` on symbol sequences, or a ``SymbolHMM`` on trajectories."""
        return self._baum_welch(model.fit, data, callback, what, kwargs)

    def fit_symbols(self, model: SymbolHMM, symbols, callback=None, what: str = "",
                    **kwargs) -> SymbolHMM:
        """As ``fit``, a ``SymbolHMM``'s HMM alone on its shared encoder's symbols."""
        return self._baum_welch(model.fit_symbols, symbols, callback, what, kwargs)

    def _baum_welch(self, fit, data, callback, what, kwargs):
        with progress(desc=f"Baum-Welch{' ' + what if what else ''}", total=self.n_iter,
                      unit="iteration") as bar:
            def step(k, hmm):
                bar.update()
                if callback is not None:
                    callback(k, hmm)

            return fit(data, n_iter=self.n_iter, tol=self.tol, floor=self.floor,
                       callback=step, **kwargs)


def check_model(study, prefix: str = "study") -> None:
    """Checks of a study's encoder and HMM settings together (``resolve`` runs them).

    A codebook of one level maps every window to one symbol, so every sigma is 1; an
    output-probability floor of 1/n_levels or more makes every emission uniform.
    """
    encoder, hmm = getattr(study, "encoder", None), getattr(study, "hmm", None)
    if not isinstance(encoder, EncoderConfig):
        return
    require(encoder.n_levels >= 2, f"{prefix}.encoder.n_levels", encoder.n_levels,
            ">= 2 (one codeword cannot tell windows apart)")
    if isinstance(hmm, HMMConfig):
        require(hmm.floor < 1.0 / encoder.n_levels, f"{prefix}.hmm.floor", hmm.floor,
                f"< 1 / {prefix}.encoder.n_levels = {1.0 / encoder.n_levels:g} (a floor "
                "that high makes every output probability uniform)")
        for key, sizes in _other_codebook_sizes(study):
            require(all(m * hmm.floor < 1 for m in sizes), f"{prefix}.{key}", sizes,
                    f"codebook sizes below 1 / {prefix}.hmm.floor = {1 / hmm.floor:g} "
                    "(with more levels the floor makes every output probability uniform)")


def _other_codebook_sizes(study):
    """The codebook sizes a study tries besides its encoder's: (key, sizes) pairs."""
    budget, monitor = getattr(study, "budget", None), getattr(study, "monitor", None)
    if getattr(budget, "levels", None):
        yield "budget.levels", list(budget.levels)
    if getattr(monitor, "n_levels", None):
        yield "monitor.n_levels", [monitor.n_levels]
    if getattr(study, "n_levels_grid", None):
        yield "n_levels_grid", list(study.n_levels_grid)


def _count(trajectories) -> str:
    return f"{len(trajectories)} trajector{'y' if len(trajectories) == 1 else 'ies'}"


def check_codebook(encoder, trajectories: list[np.ndarray], key: str,
                   columns: list[str] | None = None, levels_key="study.encoder.n_levels",
                   window_key="study.encoder.window") -> None:
    """Before any fitting: can ``encoder`` (an EncoderConfig) learn its codebook here?

    LBG needs at least ``n_levels`` distinct spectra per codebook; a source that is
    constant, or too short, or a codebook larger than the data's variety, fails with a
    ValueError naming ``key`` and the setting (``levels_key``, ``window_key``: the
    config keys that set them). The spectra are computed as the encoder would
    (normalized, windowed), which costs a fraction of the fit.
    """
    short = [i for i, x in enumerate(trajectories) if len(x) < encoder.window]
    if short:
        raise ValueError(f"{key}: {window_key}={encoder.window} is longer than trajectory "
                         f"{short[0] + 1} ({len(trajectories[short[0]])} samples): no "
                         "window fits; lower the window")
    pooled = np.concatenate(trajectories, axis=0)
    normalizer = Normalizer().fit(trajectories)
    if normalizer.constant_.all():
        raise ValueError(f"{key}: every column takes one value throughout the set "
                         f"({_count(trajectories)}, {len(pooled)} samples): a "
                         "constant signal has nothing to encode")
    hop = encoder.window // 2 if encoder.hop is None else encoder.hop
    spectra = np.concatenate([
        short_time_spectra(normalizer.transform(x), encoder.window, hop, encoder.spectrum,
                           encoder.fft_mode) for x in trajectories])  # (windows, d, F)
    groups = ([("", spectra.reshape(len(spectra), -1))] if encoder.layout == "joined" else
              [(f" in column {columns[r] if columns else r + 1!r}", spectra[:, r, :])
               for r in range(spectra.shape[1])])
    for where, vectors in groups:
        distinct = len(np.unique(vectors, axis=0))
        if distinct < encoder.n_levels:
            raise ValueError(
                f"{key}: has {distinct} distinct spectra{where} ({len(vectors)} windows of "
                f"{encoder.window} samples in {_count(trajectories)}), fewer than "
                f"{levels_key}={encoder.n_levels}: LBG cannot fill that many "
                "codewords; lower n_levels or give more (or more varied) data")


@dataclass
class Config:
    study: Any = MISSING
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    seed: int = 0
    cache_dir: str = "outputs/cache"
    use_cache: bool = True
    #: an own-data study's files (``data.source=...``); ``settings`` hands them to the
    #: study as ``study.data``. None for the papers' studies.
    data: Any = None

    def __post_init__(self):
        require(self.seed >= 0, "seed", self.seed, ">= 0")
