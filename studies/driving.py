"""Paper 000, sections 3-4: two drivers, their cascade-network models, and Table 2.

Each synthetic driver (the paper's subjects cannot be recorded) drives a random road for
about ten minutes; a cascade network learns its control strategy from 10,000 samples of
that drive and then drives a new road of the same statistics in closed loop. The
commands {delta, P} of all four drives are turned into symbols with one codebook built
from both drivers' source data, a 5-state left-right HMM is trained on each driver's
source symbols (split into subsequences), and sigma of every drive under each driver's
HMM is Table 2.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from typing import Any, Dict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb

from hmmskill.cascade import CascadeNetwork
from hmmskill.io.figures import similarity_heatmap
from hmmskill.monitor import window_end_samples
from hmmskill.similarity import (
    bootstrap_similarity,
    similarity_matrix,
    split_subsequences,
    symmetric_similarity,
)
from hmmskill.worlds.driving import (
    CarSpec,
    DriveLog,
    DriverParams,
    ModelDriver,
    Road,
    RoadSpec,
    TaskSpec,
    drive,
    make_driver,
    model_features,
)

from .app import RunContext
from .config import EncoderConfig, HMMConfig, mirror, require, require_positive

log = logging.getLogger(__name__)

DRIVERS = ("oliver", "stan")
SEQUENCES = ("oliver", "oliver_model", "stan", "stan_model")
#: Table 2 of paper 000: sigma[compared sequence][HMM trained on]
PAPER_TABLE2 = pd.DataFrame(
    [[1.000, 0.000], [0.487, 0.001], [0.052, 1.000], [0.022, 0.911]],
    index=list(SEQUENCES), columns=list(DRIVERS))
#: Version of the code whose outputs the cache holds (simulation, training, model choice);
#: bump it when any of them changes what it produces.
CACHE_VERSION = 3


RoadSpecConfig = mirror(RoadSpec, "study.road", __name__)
CarSpecConfig = mirror(CarSpec, "study.car", __name__)
TaskSpecConfig = mirror(TaskSpec, "study.task", __name__)
DriverParamsConfig = mirror(DriverParams, "study.drivers.*.params", __name__)


@dataclass
class DriverConfig:
    """One subject: every parameter of its synthetic driver, and its model's size.

    ``conf/driver/{oliver,stan}.yaml`` hold the two subjects' parameters.
    """

    params: DriverParamsConfig = field(default_factory=DriverParamsConfig)
    hidden_units: int = 30
    prev_states: int = 2
    prev_commands: int = 1


@dataclass
class DrivingStudy:
    name: str = "driving"
    drive_minutes: float = 10.0
    train_samples: int = 10_000
    road: RoadSpecConfig = field(default_factory=RoadSpecConfig)
    car: CarSpecConfig = field(default_factory=CarSpecConfig)
    task: TaskSpecConfig = field(default_factory=TaskSpecConfig)
    drivers: Dict[str, DriverConfig] = field(default_factory=dict)
    cascade: Dict[str, Any] = field(default_factory=dict)
    model_candidates: int = 3
    validation_minutes: float = 10.0
    subsequence: int = 100
    n_boot: int = 1000
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        spectrum="power", fft_mode="onesided", n_levels=64))
    hmm: HMMConfig = field(default_factory=HMMConfig)
    figure_seconds: float = 60.0
    render_view: bool = True
    record_stride: int = 5

    def __post_init__(self):
        require_positive("study", self, "drive_minutes", "train_samples", "subsequence",
                         "model_candidates", "validation_minutes",
                         "n_boot", "figure_seconds", "record_stride")
        require(sorted(self.drivers) == sorted(DRIVERS), "study.drivers",
                sorted(self.drivers), f"the two subjects {DRIVERS}")
        try:
            CascadeNetwork(**self.cascade)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"study.cascade: {exc}") from exc
        for name, driver in self.drivers.items():
            require_positive(f"study.drivers.{name}", driver, "hidden_units",
                             "prev_commands")
            require(driver.prev_states >= 0, f"study.drivers.{name}.prev_states",
                    driver.prev_states, ">= 0")

    @property
    def n_steps(self) -> int:
        return int(round(self.drive_minutes * 60 / self.car.build().control_timestep))


SCHEMA = DrivingStudy


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name="roads and cars"),
        rrb.Vertical(
            rrb.TimeSeriesView(origin="signals", contents="$origin/*/delta",
                               name="steering delta (rad)"),
            rrb.TimeSeriesView(origin="signals", contents="$origin/*/pedal",
                               name="pedal P (N)"),
            rrb.TimeSeriesView(origin="hmm", name="HMM training"),
        ),
        column_shares=[3, 2],
    ))


# ------------------------------------------------------------------ the four drives
def _source_drive(study: DrivingStudy, name: str, ctx: RunContext):
    driver = study.drivers[name]
    params = driver.params.build()
    road_seed, drive_seed = ctx.seed_for(f"road/{name}"), ctx.seed_for(f"drive/{name}")
    key = {"version": CACHE_VERSION, "driver": asdict(params), "road": asdict(study.road),
           "car": asdict(study.car), "task": asdict(study.task), "n_steps": study.n_steps, "road_seed": road_seed,
           "drive_seed": drive_seed}

    def make():
        log.info("driving: %s drives %.1f min on a random road ...", name,
                 study.drive_minutes)
        road = Road.random(study.road.build(), road_seed)
        result = drive(road, make_driver(params), study.n_steps, drive_seed,
                       car=study.car.build(), task=study.task.build())
        log.info("driving: %s done in %.1f s wall, %d off-road events", name,
                 result.wall_time, result.off_road_events)
        return result.to_arrays()

    return DriveLog.from_arrays(ctx.cache.get_or_make("driving_source", key, make)), key


def _model_drive(study: DrivingStudy, name: str, source: DriveLog, source_key: dict,
                 ctx: RunContext):
    """Train cascade networks on the source, keep the one that drives, test it.

    The paper chose its models' sizes "so that the model keeps to the road"; here each
    of ``model_candidates`` networks (different seeds, same settings) first drives a
    validation road, and the best drives the test road: first one that moves (mean
    speed at least half its driver's: a car that stops never leaves the road), then the
    fewest lane departures, then the mean speed closest to its driver's. Neither sigma
    nor any HMM takes part in the choice.
    """
    driver = study.drivers[name]
    road_seed = ctx.seed_for(f"road/{name}_model")
    validation_seed = ctx.seed_for(f"road/{name}_validation")
    drive_seed = ctx.seed_for(f"drive/{name}_model")
    sample_seed = ctx.seed_for(f"samples/{name}")
    net_seeds = [ctx.seed_for(f"cascade/{name}/{k}") for k in range(study.model_candidates)]
    key = {"version": CACHE_VERSION, "source": source_key, "model": asdict(driver),
           "cascade": study.cascade, "train_samples": study.train_samples,
           "validation_minutes": study.validation_minutes,
           "seeds": [road_seed, validation_seed, drive_seed, sample_seed, *net_seeds]}
    car, task = study.car.build(), study.task.build()

    def make():
        X, Y = model_features(source, driver.prev_states, driver.prev_commands)
        rng = np.random.default_rng(sample_seed)
        rows = rng.choice(len(X), size=min(study.train_samples, len(X)), replace=False)
        validation_road = Road.random(study.road.build(), validation_seed)
        n_validation = int(round(study.validation_minutes * 60 / car.control_timestep))
        candidates = []
        for k, seed in enumerate(net_seeds):
            log.info("driving: training %s's cascade network %d/%d (%d units, %d inputs, "
                     "%d samples) ...", name, k + 1, len(net_seeds), driver.hidden_units,
                     X.shape[1], rows.size)
            net = CascadeNetwork(n_hidden=driver.hidden_units, random_state=seed,
                                 **study.cascade).fit(X[rows], Y[rows])
            trial = drive(validation_road, ModelDriver(net, driver.prev_states,
                                                       driver.prev_commands),
                          n_validation, drive_seed, car=car, task=task)
            speed_ratio = trial.v_eta.mean() / source.v_eta.mean()
            log.info("driving: candidate %d drives the validation road: %d off-road "
                     "events, speed %.2f of %s's", k + 1, trial.off_road_events,
                     speed_ratio, name)
            candidates.append((speed_ratio < 0.5, trial.off_road_events,
                               abs(speed_ratio - 1), k, net, speed_ratio))
        *_, chosen, net, _ = min(candidates, key=lambda c: c[:4])
        rms = np.sqrt(np.mean((net.predict(X[rows]) - Y[rows]) ** 2, axis=0))
        log.info("driving: %s's model (candidate %d) drives %.1f min on a new road ...",
                 name, chosen + 1, study.drive_minutes)
        road = Road.random(study.road.build(), road_seed)
        result = drive(road, ModelDriver(net, driver.prev_states, driver.prev_commands),
                       study.n_steps, drive_seed, car=car, task=task)
        log.info("driving: %s's model done in %.1f s wall, %d off-road events", name,
                 result.wall_time, result.off_road_events)
        return {**result.to_arrays(), "train_rms": rms, "activations":
                np.array(net.activations_), "history": np.asarray(net.history_),
                "n_inputs": np.array(X.shape[1]), "chosen": np.array(chosen),
                "validation": np.array([[c[1], c[5]] for c in
                                        sorted(candidates, key=lambda c: c[3])])}

    arrays = ctx.cache.get_or_make("driving_model", key, make)
    return DriveLog.from_arrays(arrays), arrays


# ------------------------------------------------------------------ the study
def run(study: DrivingStudy, ctx: RunContext) -> None:
    drives: dict[str, DriveLog] = {}
    models: dict[str, dict] = {}
    for name in DRIVERS:
        drives[name], key = _source_drive(study, name, ctx)
        drives[f"{name}_model"], models[name] = _model_drive(study, name, drives[name], key,
                                                             ctx)

    signals = {name: d.commands for name, d in drives.items()}
    encoder = study.encoder.build(random_state=ctx.seed_for("encoder"))
    encoder.fit([signals["oliver"], signals["stan"]])  # one codebook from both sources
    symbols = {name: encoder.transform(sig) for name, sig in signals.items()}
    pieces = {name: split_subsequences(sym, study.subsequence)
              for name, sym in symbols.items()}
    hmms = {}
    for name in SEQUENCES:
        hmm = study.hmm.build(encoder.n_symbols_, ctx.seed_for(f"hmm/{name}"))
        study.hmm.fit(hmm, pieces[name])
        hmms[name] = hmm
        ctx.recording.series(f"hmm/training/{name}", hmm.history_, timeline="iteration")
    log.info("driving: HMMs trained on %s symbols",
             {n: sum(len(p) for p in pieces[n]) for n in DRIVERS})

    table = similarity_matrix({d: hmms[d] for d in DRIVERS}, pieces)
    _report_table2(study, table, hmms, pieces, ctx)
    _report_drives(study, drives, models, symbols, encoder, ctx)
    _checks(table, ctx)
    ctx.save_figure(similarity_heatmap(
        table, "Table 2: sigma of each drive (rows) under each driver's HMM (columns)",
        paper=PAPER_TABLE2), "table2_heatmap.png")
    for number, name in ((6, "oliver"), (7, "stan")):
        _command_figure(number, name, drives, study.figure_seconds, ctx)
    if study.render_view:
        _driver_view(study, ctx)
    _record(study, drives, symbols, encoder, ctx)


def _report_table2(study, table, hmms, pieces, ctx: RunContext) -> None:
    for hmm_name in DRIVERS:
        for seq in SEQUENCES:
            low, high, _ = bootstrap_similarity(
                hmms[hmm_name], pieces[hmm_name], pieces[seq], n_boot=study.n_boot,
                random_state=ctx.seed_for(f"boot/{seq}/{hmm_name}"))
            ctx.results.add(f"sigma/{seq}/{hmm_name}", float(table.loc[seq, hmm_name]),
                            paper=float(PAPER_TABLE2.loc[seq, hmm_name]),
                            note=f"95% bootstrap CI [{low:.3f}, {high:.3f}] (resampling "
                                 f"{study.subsequence}-symbol subsequences, HMM fixed)")
    for a, b in (("oliver", "oliver_model"), ("stan", "stan_model"), ("oliver", "stan"),
                 ("oliver_model", "stan_model")):
        value = symmetric_similarity(hmms[a], hmms[b], pieces[a], pieces[b])
        ctx.results.add(f"symmetric/{a}/{b}", value,
                        note="sqrt(P_VU P_UV / (P_UU P_VV)), an HMM trained on each drive")


def _report_drives(study, drives, models, symbols, encoder, ctx: RunContext) -> None:
    paper_symbols = {"oliver": 2900, "stan": 3710}
    for name in DRIVERS:
        ctx.results.add(f"symbols/{name}", len(symbols[name]), paper=paper_symbols[name],
                        note=f"{study.drive_minutes:g} min at 50 Hz, window "
                             f"{encoder.window}, hop {encoder.effective_hop}; the "
                             "paper's drives were about 7.7 and 9.9 min")
        rms = models[name]["train_rms"]
        ctx.results.add(f"rms/{name}_model/delta", float(rms[0]),
                        note="training RMS of delta(k+1) in rad (static error: small "
                             "because delta(k) is an input)")
        ctx.results.add(f"rms/{name}_model/pedal", float(rms[1]),
                        note="training RMS of P(k+1) in N")
        activations = pd.Series(models[name]["activations"]).value_counts().to_dict()
        validation = models[name]["validation"]
        chosen = int(models[name]["chosen"])
        ctx.results.add(f"cascade/{name}_model/chosen_candidate", chosen + 1,
                        note="of " + ", ".join(
                            f"#{k + 1}: {int(ev)} off-road, speed {ratio:.2f}x"
                            for k, (ev, ratio) in enumerate(validation))
                             + f" on a {study.validation_minutes:g}-min validation road "
                               "(moving at >= half the driver's speed, then fewest "
                               "departures, then speed closest to the driver's)")
        ctx.results.add(f"cascade/{name}_model/hidden_units",
                        len(models[name]["activations"]),
                        paper=study.drivers[name].hidden_units,
                        note=f"activations chosen: {activations}; "
                             f"{int(models[name]['n_inputs'])} inputs, "
                             f"{study.drivers[name].prev_states} previous states")
    for name, d in drives.items():
        ctx.results.add(f"offroad/{name}", d.off_road_events,
                        note=f"lane departures in {len(d) / 50 / 60:.1f} min "
                             f"({d.resets} put back on the road); mean speed "
                             f"{d.v_eta.mean():.1f} m/s")


def _checks(table: pd.DataFrame, ctx: RunContext) -> None:
    """The paper's qualitative findings, as 1 (holds) or 0 (does not)."""
    far = max(table.loc["stan", "oliver"], table.loc["oliver", "stan"]) < 0.5
    own = (table.loc["oliver_model", "oliver"] > table.loc["oliver_model", "stan"]
           and table.loc["stan_model", "stan"] > table.loc["stan_model", "oliver"])
    calm = table.loc["stan_model", "stan"] > table.loc["oliver_model", "oliver"]
    ctx.results.add("finding/styles_far_apart", int(far), paper=1,
                    note="both cross terms (Stan under Oliver's HMM and back) < 0.5")
    ctx.results.add("finding/models_closer_to_own_driver", int(own), paper=1,
                    note="each model's sigma higher under its own driver's HMM")
    ctx.results.add("finding/calm_model_closer_than_sharp", int(calm), paper=1,
                    note="sigma(Stan's model | Stan) > sigma(Oliver's model | Oliver); "
                         "paper: 0.911 > 0.487")


# ------------------------------------------------------------------ figures, recording
def _command_figure(number: int, name: str, drives, seconds: float, ctx) -> None:
    n = int(seconds * 50)
    fig, axes = plt.subplots(2, 2, figsize=(10, 5), sharex=True, sharey="row")
    for col, (label, key) in enumerate((("source", name), ("model", f"{name}_model"))):
        d = drives[key]
        t = d.t[:n]
        axes[0, col].plot(t, d.delta[:n], lw=0.8)
        axes[1, col].plot(t, d.pedal[:n], lw=0.8, color="tab:red")
        axes[0, col].set_title(f"{name.capitalize()}: {label} "
                               f"({'training data' if label == 'source' else 'model-generated'})")
        axes[1, col].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("steering delta (rad)")
    axes[1, 0].set_ylabel("pedal P (N)")
    fig.suptitle(f"Figure {number}: {name.capitalize()}'s driving data, source (left) and "
                 "model (right), first {:.0f} s".format(seconds))
    ctx.save_figure(fig, f"fig{number}_{name}_commands.png")


def _driver_view(study: DrivingStudy, ctx: RunContext) -> None:
    """Figure 5: the driver's perspective preview, rendered offscreen by MuJoCo."""
    from hmmskill.worlds.driving import CarPhysics
    from hmmskill.worlds.driving.render import render_driver_view

    road = Road.random(study.road.build(), ctx.seed_for("road/stan"))
    physics = CarPhysics.from_spec(study.car.build())
    try:
        s = 150.0
        x, y, heading = road.point(s)
        physics.set_state(float(x), float(y), float(heading), 20.0)
        image = render_driver_view(physics, road, height=240, width=320, s=s)
    finally:
        physics.free()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.imshow(image)
    ax.set_axis_off()
    ax.set_title("Figure 5: the driver's perspective preview of the road ahead")
    ctx.save_figure(fig, "fig5_driver_view.png")
    ctx.recording.static("world/driver_view", rr.Image(image))


def _record(study: DrivingStudy, drives, symbols, encoder, ctx: RunContext) -> None:
    stride = study.record_stride
    car = study.car.build()
    for index, (name, d) in enumerate(drives.items()):
        # Each drive has its own road; lay them side by side so all four are visible.
        offset = np.array([0.0, 400.0 * index, 0.0])
        road = Road.random(study.road.build(), ctx.seed_for(f"road/{name}"))
        median = road.polyline(ds=5.0, s_end=float(d.s.max()) + 100)
        ctx.recording.static(f"world/{name}/road", rr.LineStrips3D(
            [np.c_[median[:, 0], median[:, 1], np.zeros(len(median))] + offset],
            colors=[[90, 90, 90]]))
        ctx.recording.static(f"world/{name}/car", rr.Boxes3D(
            half_sizes=[[car.body_length / 2, car.width / 2, 0.7]],
            colors=[[200, 60, 60] if "oliver" in name else [60, 120, 200]]))
        steps = np.arange(0, len(d), stride)
        yaw = d.yaw[steps]
        quat = np.c_[np.cos(yaw / 2), np.zeros((len(steps), 2)), np.sin(yaw / 2)]
        ctx.recording.poses(f"world/{name}/car", np.c_[d.x[steps], d.y[steps],
                                                        np.full(len(steps), 0.7)] + offset,
                            quat, steps=steps, seconds_per_step=car.control_timestep)
        for signal in ("delta", "pedal", "omega", "v_xi", "v_eta"):
            ctx.recording.series(f"signals/{name}/{signal}", getattr(d, signal)[steps],
                                 steps=steps, seconds_per_step=car.control_timestep)
        window_steps = window_end_samples(len(symbols[name]), encoder.window,
                                          encoder.effective_hop)
        ctx.recording.series(f"hmm/symbols/{name}", symbols[name], steps=window_steps,
                             seconds_per_step=car.control_timestep)
