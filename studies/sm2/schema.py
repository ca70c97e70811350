"""The settings shared by the three SM^2 studies, and the signal each space learns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, List, Optional

from hmmskill.monitor import ALARMS, DETECTORS, MahalanobisMonitor, MistakeMonitor
from hmmskill.spectra import SPECTRA
from hmmskill.worlds import sm2
from hmmskill.worlds.sm2 import closed_loop

from .._app.config import (
    EncoderConfig,
    HMMConfig,
    check_model,
    require,
    require_list,
    require_positive,
)

RANK_BY = ("total", "per_symbol")
#: What the corrector gives the arm while its monitor flags (`CorrectionConfig.policy`).
POLICIES = ("reference", "stop")
#: The signal each space's HMM learns, as a (T, d) array of one operation.
SIGNALS = {
    "cartesian": lambda op: op.z[:, None],
    "joint": lambda op: op.joints,
    "velocity": lambda op: op.vz[:, None],
}


@dataclass
class MonitorConfig:
    """The mistake monitor (`hmmskill.monitor.MistakeMonitor`) and how it is measured.

    Measured on held-out folds: the operations are split into `folds` folds stratified
    by quality; for fold k the encoder and HMM are fitted on the other folds but for
    the smooth operations of fold k + 1, on which each threshold is set (a good
    operator's calibration session: the one use of a quality label), and only fold k
    is scored. n_levels: the monitor encoder's codebook size (None: study.encoder's).

    encoding: the window feature (`SymbolEncoder.spectrum`) of the monitor's encoder,
    whose numbers are `monitor/...`; encodings: those measured side by side (rows
    `monitor/<encoding>/<detector>/...`, the study's own `study.encoder` as
    `paper_encoding`). detector: the one whose numbers are `monitor/...` and the
    alarms the correction uses; compare: every detector measured side by side. alarm,
    drift, alarms_per_minute (the label-free budget that sets each threshold on the
    calibration operations), background_states, max_substates: the monitor's
    settings. tolerance: seconds after a mistake's onset in which an alarm counts as
    its detection (and not as a false alarm). curve_budgets: the budgets swept for the
    operating curves. baseline_ridge: the shrinkage of the Mahalanobis baseline
    (`monitor/baseline/...`, on the `encoding`'s window features).
    """

    folds: int = 5
    n_levels: Optional[int] = 64
    encoding: str = "signed"
    encodings: List[str] = field(default_factory=lambda: ["signed", "waveform",
                                                          "relative_waveform"])
    detector: str = "increment"
    compare: List[str] = field(default_factory=lambda: list(DETECTORS))
    alarm: str = "window"
    drift: float = 1.0
    alarms_per_minute: float = 1.0
    background_states: int = 1
    max_substates: int = 8
    tolerance: float = 1.0
    curve_budgets: List[float] = field(default_factory=lambda: [0.25, 0.5, 1.0, 2.0, 4.0])
    baseline_ridge: float = 1e-3

    def __post_init__(self):
        require(self.folds >= 2, "study.monitor.folds", self.folds, ">= 2")
        require(self.n_levels is None or self.n_levels >= 2, "study.monitor.n_levels",
                self.n_levels, "null or >= 2")
        for key, value in (("encoding", self.encoding), *(("encodings", e)
                                                          for e in self.encodings)):
            require(value in SPECTRA, f"study.monitor.{key}", value, f"one of {SPECTRA}")
        require_list("study.monitor.encodings", self.encodings, "encodings")
        require_list("study.monitor.compare", self.compare, "detectors")
        require(self.baseline_ridge > 0, "study.monitor.baseline_ridge",
                self.baseline_ridge, "> 0")
        for key, value in (("detector", self.detector), *(("compare", d) for d in self.compare)):
            require(value in DETECTORS, f"study.monitor.{key}", value, f"one of {DETECTORS}")
        require(self.detector in self.compare, "study.monitor.detector", self.detector,
                f"one of study.monitor.compare = {self.compare}")
        require(self.alarm in ALARMS, "study.monitor.alarm", self.alarm, f"one of {ALARMS}")
        require(self.drift >= 0, "study.monitor.drift", self.drift, ">= 0")
        require_positive("study.monitor", self, "alarms_per_minute", "background_states",
                         "max_substates", "tolerance")
        require_list("study.monitor.curve_budgets", self.curve_budgets,
                     "alarms per minute > 0", lambda v: v > 0)

    def build(self, detector: str, random_state: int,
              alarms_per_minute: float | None = None) -> MistakeMonitor:
        return MistakeMonitor(detector, self.alarm, self.drift,
                              alarms_per_minute or self.alarms_per_minute,
                              self.background_states, self.max_substates, random_state)

    def baseline(self, alarms_per_minute: float | None = None) -> MahalanobisMonitor:
        return MahalanobisMonitor(self.alarm, self.drift,
                                  alarms_per_minute or self.alarms_per_minute,
                                  self.baseline_ridge)


@dataclass
class BudgetConfig:
    """enabled: also train and score the model with the codebook size that paper 000's
    rule allows (rows `budget/...`); levels: the codebook sizes swept; symbols_per_parameter:
    the least training symbols (windows) per free HMM parameter."""

    enabled: bool = True
    levels: List[int] = field(default_factory=lambda: [16, 32, 64, 128, 256])
    symbols_per_parameter: float = 10.0

    def __post_init__(self):
        require_list("study.budget.levels", self.levels, "codebook sizes >= 2",
                     lambda v: v >= 2)
        require_positive("study.budget", self, "symbols_per_parameter")


@dataclass
class CorrectionConfig:
    """enabled: run the correction (re-simulates every operation: about 0.3 s each).
    n_operations: re-run the first this many (None: all). release_windows: likely windows
    of the operator in a row that end a substitution (2 = a whole window after it).
    takeover_time, blend_time: seconds over which the command passes to the reference on
    an alarm, and back to the operator on release (minimum-jerk ramps; 0: at once).
    max_substitution_time: the longest substitution in seconds (0: no limit).
    policy: what the arm gets while the monitor flags: "reference" (the fold's most
    likely training operation's Z velocity from the aligned point of the task) or
    "stop" (Z velocity 0: the mistaken command is refused and nothing else is done)."""

    enabled: bool = True
    policy: str = "stop"  # chosen on seeds 0-4
    n_operations: Optional[int] = None
    release_windows: int = 2
    takeover_time: float = 0.05
    blend_time: float = 0.2
    max_substitution_time: float = 2.0  # a planted mistake lasts at most about 1 s

    def check(self, n_operations: int, space: str) -> None:
        require(self.policy in POLICIES, "study.correction.policy", self.policy,
                f"one of {POLICIES}")
        if self.enabled:
            require(space in closed_loop.SPACES, "study.correction.enabled", self.enabled,
                    f"false in the {space} space (correction runs in {tuple(closed_loop.SPACES)})")
        if self.n_operations is not None:
            require(1 <= self.n_operations <= n_operations, "study.correction.n_operations",
                    self.n_operations, f"in [1, study.n_operations = {n_operations}]")
        require(self.release_windows >= 1, "study.correction.release_windows",
                self.release_windows, ">= 1")
        for key in ("takeover_time", "blend_time", "max_substitution_time"):
            require(getattr(self, key) >= 0, f"study.correction.{key}", getattr(self, key),
                    ">= 0")


@dataclass
class SluggishConfig:
    """enabled: run every held-out operation again with a `hmmskill.pace.PaceExecutor`
    (the fold's skill model, calibrated on its calibration operations) between operator
    and arm (rows `sluggish/...`). slack, progress_tol, agree_samples, agree_tol,
    tracking: the executor's settings (chosen on seeds 0-4)."""

    enabled: bool = True
    slack: int = 0
    progress_tol: float = 0.005
    agree_samples: int = 80
    agree_tol: float = 0.05
    tracking: float = 2.0

    def check(self, space: str) -> None:
        if self.enabled:
            require(space in closed_loop.SPACES, "study.sluggish.enabled", self.enabled,
                    f"false in the {space} space (the executor runs in "
                    f"{tuple(closed_loop.SPACES)})")
        for key in ("slack", "progress_tol", "agree_tol", "tracking"):
            require(getattr(self, key) >= 0, f"study.sluggish.{key}", getattr(self, key),
                    ">= 0")
        require(self.agree_samples >= 1, "study.sluggish.agree_samples",
                self.agree_samples, ">= 1")

    def settings(self) -> dict:
        return {"slack": self.slack, "progress_tol": self.progress_tol,
                "agree_samples": self.agree_samples, "agree_tol": self.agree_tol,
                "tracking": self.tracking}


@dataclass
class Sm2Study:
    """Settings shared by the three SM^2 studies; a subclass fixes SPACE and the defaults.

    n_operations, quality_mix (smooth, sluggish, mistaken), max_duration (s): the
    simulated data set (the world and IK keep their defaults). rank_by: which score
    ranks ("total" log P(O|lambda) as the paper, or "per_symbol", its mean per window);
    length_strata: strata of similar length for `auc/length_controlled`.
    converge_fraction: iterations_to_converge is the first iteration whose training
    log-likelihood is within this fraction of the total rise of its final value.
    online_batch: operations per `partial_fit` call; online_every: rank all operations
    after every this many arrivals. monitor: the mistake monitor (`MonitorConfig`);
    budget: the codebook by paper 000's rule (`BudgetConfig`); correction: the
    closed-loop correction's settings (`CorrectionConfig`); sluggish: the pace
    executor's (`SluggishConfig`).
    """

    SPACE: ClassVar[str] = ""
    FIGURE: ClassVar[int] = 0
    PAPER: ClassVar[dict] = {}

    name: str = ""
    n_operations: int = 100
    quality_mix: List[float] = field(default_factory=lambda: [0.6, 0.2, 0.2])
    max_duration: float = 90.0
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        window=16, hop=8, spectrum="amplitude", fft_mode="twosided", n_levels=256))
    hmm: HMMConfig = field(default_factory=HMMConfig)
    rank_by: str = "total"
    length_strata: int = 5
    converge_fraction: float = 0.01
    online_batch: int = 1
    online_every: int = 10
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    correction: CorrectionConfig = field(default_factory=CorrectionConfig)
    sluggish: SluggishConfig = field(default_factory=SluggishConfig)

    def __post_init__(self):
        require_positive("study", self, "n_operations", "max_duration", "converge_fraction",
                         "online_batch", "online_every", "length_strata")
        require(self.n_operations >= 4, "study.n_operations", self.n_operations, ">= 4")
        require(self.n_operations >= 2 * self.monitor.folds, "study.n_operations",
                self.n_operations, f">= 2 * study.monitor.folds = {2 * self.monitor.folds} "
                "(every fold holds out operations and trains on the rest)")
        require(self.rank_by in RANK_BY, "study.rank_by", self.rank_by, f"one of {RANK_BY}")
        require(self.converge_fraction < 1, "study.converge_fraction",
                self.converge_fraction, "< 1")
        check_model(self)
        self.correction.check(self.n_operations, self.SPACE)
        self.sluggish.check(self.SPACE)
        layout = "streams" if self.SPACE == "joint" else "joined"
        require(self.encoder.layout == layout, "study.encoder.layout", self.encoder.layout,
                f"{layout!r} in the {self.SPACE} space")
        try:
            self.operator_params()
        except ValueError as exc:
            raise ValueError(f"study.quality_mix: {exc}") from exc

    @property
    def window_hop(self) -> tuple[int, int]:
        """The encoder's window and hop in samples (the hop defaults to half the window)."""
        return self.encoder.window, self.encoder.hop or self.encoder.window // 2

    def tolerance_samples(self, sample_rate: float) -> int:
        """`study.monitor.tolerance` in samples."""
        return round(self.monitor.tolerance * sample_rate)

    def operator_params(self) -> sm2.OperatorParams:
        return sm2.OperatorParams(quality_mix=tuple(float(p) for p in self.quality_mix))



@dataclass
class Sm2Cartesian(Sm2Study):
    """Paper 001, experiment 1 (Figures 7 and 8): Z position of the tool, one codebook
    of 256, B is 256 x 5, 15 iterations."""

    SPACE = "cartesian"
    FIGURE = 8
    PAPER = {"best": 95, "worst": 60}

    name: str = "sm2_cartesian"


@dataclass
class Sm2Joint(Sm2Study):
    """Paper 001, experiment 2 (Figure 9): seven streams, one codebook of 256 per joint,
    seven 256 x 5 output matrices whose product is the emission (Eqs. 10, 14, 15), 15
    iterations."""

    SPACE = "joint"
    FIGURE = 9
    PAPER = {"best": 77, "worst": 4}

    name: str = "sm2_joint"
    monitor: MonitorConfig = field(default_factory=lambda: MonitorConfig(encoding="waveform"))
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        window=16, hop=8, spectrum="amplitude", fft_mode="twosided", layout="streams",
        n_levels=256))
    sluggish: SluggishConfig = field(default_factory=lambda: SluggishConfig(enabled=False))
    correction: CorrectionConfig = field(
        default_factory=lambda: CorrectionConfig(enabled=False))


@dataclass
class Sm2Velocity(Sm2Study):
    """Paper 001, experiment 3 (Figure 10): Z velocity of the tool, one codebook of 256,
    B is 256 x 5, 12 iterations."""

    SPACE = "velocity"
    FIGURE = 10
    PAPER = {"best": 49, "worst": 4}

    name: str = "sm2_velocity"
    monitor: MonitorConfig = field(
        default_factory=lambda: MonitorConfig(encoding="relative_waveform"))
    hmm: HMMConfig = field(default_factory=lambda: HMMConfig(n_iter=12))
