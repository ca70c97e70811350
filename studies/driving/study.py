"""Paper 000, sections 3-4: two drivers, their cascade-network models, and Table 2.

Each synthetic driver (the paper's subjects cannot be recorded) drives a random road for
about ten minutes (the source); a cascade network learns its control strategy from
10,000 samples of another ten minutes in which the car was perturbed (DART: the
driver's corrections are the labels; ``studies/driving/models.py``) and then drives a new
road of the same statistics in closed loop. The commands {delta, P} of the four drives
(two sources, two models) are turned into symbols with one codebook built from both
drivers' source data, a 5-state left-right HMM is trained on each driver's source
symbols (split into subsequences), and sigma of every drive under each driver's HMM is
Table 2.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Optional

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb

from hmmskill.io.figures import similarity_heatmap
from hmmskill.io.progress import progress
from hmmskill.io.recording import bar_view, series_view
from hmmskill.monitor import subsequence_scores, window_end_samples
from hmmskill.similarity import (
    bootstrap_similarity,
    similarity_matrix,
    symmetric_similarity,
)
from hmmskill.worlds.driving import Road

from .._app.config import block_text, check_block, require_positive
from .._app.run import RunContext
from .drives import source_drive
from .models import (
    SOUND_DEPARTURES,
    SOUND_SPEED_RATIO,
    TrainedModel,
    driving_findings,
    is_sound,
    train_model,
)
from .settings import DRIVERS, DrivingSettings
from .symbols import command_symbols, validating_hmm

log = logging.getLogger(__name__)

SEQUENCES = ("oliver", "oliver_model", "stan", "stan_model")
#: Table 2 of paper 000: sigma[compared sequence][HMM trained on]
PAPER_TABLE2 = pd.DataFrame(
    [[1.000, 0.000], [0.487, 0.001], [0.052, 1.000], [0.022, 0.911]],
    index=list(SEQUENCES), columns=list(DRIVERS))


@dataclass
class DrivingStudy(DrivingSettings):
    name: str = "driving"
    n_boot: int = 1000
    bootstrap_block: Optional[int] = None
    figure_seconds: float = 60.0
    render_view: bool = True
    view_frames: int = 30
    record_stride: int = 5

    def __post_init__(self):
        super().__post_init__()
        require_positive("study", self, "n_boot", "figure_seconds", "record_stride",
                         "view_frames")
        check_block("study.bootstrap_block", self.bootstrap_block)




#: Half the extent (m) of the box a 3-D view keeps in sight around each car.
FOLLOW_HALF_EXTENT = (15.0, 6.0, 4.0)
#: Each drive's colour, its car's and its lines': a driver's own and (lighter) its model's.
COLOURS = {"oliver": (200, 60, 60), "oliver_model": (240, 150, 130),
           "stan": (60, 120, 200), "stan_model": (130, 190, 240)}


def blueprint(study=None) -> rrb.Blueprint:
    """A view per drive that follows its car, the driver's view along Stan's drive, and
    the signals in tabs of two plots each, on the ``sim_time`` timeline."""
    follow = [rrb.Spatial3DView(origin=f"world/{name}", name=f"{name}: following the car",
                                eye_controls=rrb.EyeControls3D(
                                    tracking_entity=f"world/{name}/car/frame"))
              for name in SEQUENCES]
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Vertical(
            rrb.Tabs(*follow),
            rrb.Spatial2DView(origin="driver_view", name="Stan's view of the road ahead"),
            row_shares=[3, 2],
        ),
        rrb.Tabs(
            rrb.Vertical(series_view("signals/delta", "steering delta (rad)"),
                         series_view("signals/pedal", "pedal P (N)"), name="commands"),
            rrb.Vertical(series_view("signals", "forward v_eta and lateral v_xi speed (m/s)",
                               contents=["signals/v_eta/**", "signals/v_xi/**"]),
                         series_view("signals/omega", "yaw rate omega (rad/s)"), name="motion"),
            rrb.Vertical(series_view("hmm/window_loglik",
                               "log P per symbol under each driver's HMM"),
                         series_view("hmm/symbols", "symbols"), name="HMM scores"),
            rrb.Grid(*[bar_view(origin=f"hmm/training/{name}",
                                        name=f"{name}: HMM training, rise per iteration")
                       for name in SEQUENCES], name="HMM training"),
        ),
        column_shares=[3, 2],
    ), rrb.TimePanel(timeline="sim_time", state="collapsed"), collapse_panels=True)


def summary_tables(rows: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """For a sweep's report: Table 2 as the median over seeds, beside the paper's
    (``rows``: one group's summary rows, with ``quantity`` and ``median``)."""
    median = rows.set_index("quantity")["median"]
    names = [f"sigma/{v}/{u}" for v in SEQUENCES for u in DRIVERS]
    if not set(names) <= set(median.index):
        return []
    table = pd.DataFrame(index=list(SEQUENCES))
    for u in DRIVERS:
        table[f"{u}'s HMM: ours (median)"] = [float(median[f"sigma/{v}/{u}"])
                                              for v in SEQUENCES]
        table[f"{u}'s HMM: paper"] = PAPER_TABLE2[u]
    table.index.name = "compared drive"
    return [("Table 2, sigma of each drive (rows) under each driver's HMM: the median "
             "over the seeds beside the paper's", table)]


# ------------------------------------------------------------------ the study
def run(study: DrivingStudy, ctx: RunContext) -> None:
    drives = {}
    models: dict[str, TrainedModel] = {}
    for name in DRIVERS:
        drives[name] = source_drive(study, name, ctx)
        models[name] = train_model(study, name, ctx)
        drives[f"{name}_model"] = models[name].test

    encoder, symbols, pieces = command_symbols(study, drives, ctx)
    hmms = {}
    for name in SEQUENCES:
        hmms[name] = hmm = validating_hmm(study, encoder, [symbols[name]], name, ctx)
        ctx.recording.training_curve(f"hmm/training/{name}", hmm.history_)
    log.info("driving: HMMs trained on %s symbols",
             {n: sum(len(p) for p in pieces[n]) for n in DRIVERS})

    table = similarity_matrix({d: hmms[d] for d in DRIVERS}, pieces)
    intervals = _report_table2(study, table, hmms, pieces, ctx)
    _report_drives(study, drives, models, symbols, encoder, ctx)
    _checks(table, ctx)
    ctx.save_figure(similarity_heatmap(
        table, "Table 2: sigma of each drive (rows) under each driver's HMM (columns)",
        paper=PAPER_TABLE2, intervals=intervals), "table2_heatmap.png")
    for number, name in ((6, "oliver"), (7, "stan")):
        _command_figure(number, name, drives, study.figure_seconds, ctx)
    if study.render_view:
        _driver_view(study, ctx)
        _driver_frames(study, drives["stan"], ctx)
    _record(study, drives, symbols, encoder, hmms, ctx)


def _report_table2(study, table, hmms, pieces, ctx: RunContext) -> dict[tuple, tuple]:
    """Table 2's rows (each sigma with its bootstrap interval) and the symmetric forms;
    returns the intervals by (compared drive, HMM)."""
    intervals = {}
    for hmm_name in DRIVERS:
        for seq in SEQUENCES:
            low, high, _ = bootstrap_similarity(
                hmms[hmm_name], pieces[hmm_name], pieces[seq], n_boot=study.n_boot,
                block=study.bootstrap_block,
                random_state=ctx.seed_for(f"boot/{seq}/{hmm_name}"))
            ctx.results.add(f"sigma/{seq}/{hmm_name}", float(table.loc[seq, hmm_name]),
                            paper=float(PAPER_TABLE2.loc[seq, hmm_name]),
                            note=f"95% bootstrap CI [{low:.3f}, {high:.3f}] (resampling "
                                 f"{study.subsequence}-symbol subsequences in blocks of "
                                 f"{block_text(study.bootstrap_block)}, HMM fixed)")
            ctx.results.add(f"sigma/{seq}/{hmm_name}/ci_low", low, note="95% bootstrap")
            ctx.results.add(f"sigma/{seq}/{hmm_name}/ci_high", high, note="95% bootstrap")
            intervals[seq, hmm_name] = (low, high)
    symmetric = {}
    for a, b in (("oliver", "oliver_model"), ("stan", "stan_model"), ("oliver", "stan"),
                 ("oliver_model", "stan_model")):
        symmetric[a, b] = value = symmetric_similarity(hmms[a], hmms[b], pieces[a], pieces[b])
        ctx.results.add(f"symmetric/{a}/{b}", value,
                        note="sqrt(P_VU P_UV / (P_UU P_VV)), an HMM trained on each drive")
    ctx.results.add("finding/calm_model_closer_than_sharp/symmetric",
                    int(symmetric["stan", "stan_model"] > symmetric["oliver", "oliver_model"]),
                    paper=1, note="the third finding by the symmetric sigma: "
                                  "symmetric(Stan, his model) > symmetric(Oliver, his model)")
    return intervals


def _report_drives(study, drives, models, symbols, encoder, ctx: RunContext) -> None:
    paper_symbols = {"oliver": 2900, "stan": 3710}
    for name in DRIVERS:
        ctx.results.add(f"symbols/{name}", len(symbols[name]), paper=paper_symbols[name],
                        note=f"{study.drive_minutes:g} min at 50 Hz, window "
                             f"{encoder.window}, hop {encoder.effective_hop}; the "
                             "paper's drives were about 7.7 and 9.9 min")
        arrays = models[name].arrays
        rms = arrays["train_rms"]
        ctx.results.add(f"rms/{name}_model/delta", float(rms[0]),
                        note="training RMS of delta(k+1) in rad (static error: small "
                             "because delta(k) is an input; on the perturbed "
                             "demonstrations' rows it was fitted on, their previous "
                             "commands jittered, so larger than on clean driving)")
        ctx.results.add(f"rms/{name}_model/pedal", float(rms[1]),
                        note="training RMS of P(k+1) in N, on the rows it was fitted on")
        activations = pd.Series(arrays["activations"]).value_counts().to_dict()
        validation = arrays["validation"]
        chosen = int(arrays["chosen"])
        labels = [f"#{k + 1}" for k in range(study.model_candidates)] + ["#committee"]
        tried = ", ".join(f"{labels[k]}: {int(ev)} off-road, speed "
                          + "/".join(f"{r:.3f}" for r in ratios) + "x"
                          for k, (ev, *ratios) in enumerate(validation))
        ctx.results.add(f"cascade/{name}_model/chosen_candidate", chosen + 1,
                        note=f"of {tried} (speed over the driver's, per road) on "
                             f"{study.validation_roads} validation road(s) of "
                             f"{study.validation_minutes:g} min with the demonstrations' "
                             "perturbations, ranked by validation_rank: sound on every "
                             "road first (>= 0.8 of the driver's speed, <= 2 departures "
                             "per 10 min), then fewer slow roads, fewer departures, speed "
                             "closest to the driver's, the lower number")
        ctx.results.add(f"cascade/{name}_model/hidden_units",
                        len(arrays["activations"]),
                        paper=study.drivers[name].hidden_units,
                        note=f"activations chosen: {activations}; "
                             f"{int(arrays['n_inputs'])} inputs, "
                             f"{study.drivers[name].prev_states} previous states")
        model = models[name]
        ctx.results.add(f"closed_loop/speed_ratio/{name}_model", model.speed_ratio,
                        note=f"mean speed on the {study.drive_minutes:g}-min test road, "
                             f"{model.test.v_eta.mean():.1f} m/s, over {name}'s on the same "
                             f"road from the same start, {model.reference.v_eta.mean():.1f} "
                             "m/s; target >= 0.8")
        sound = is_sound([model.speed_ratio], model.test.off_road_events,
                         study.drive_minutes)
        ctx.results.add(f"finding/{name}_model_sound", int(sound),
                        note=f"on the test road: >= {SOUND_SPEED_RATIO} of {name}'s speed "
                             f"({model.speed_ratio:.2f}) and <= {SOUND_DEPARTURES} lane "
                             f"departures per 10 min ({model.test.off_road_events} in "
                             f"{study.drive_minutes:g} min); the drivers have none")
    for name, d in drives.items():
        ctx.results.add(f"offroad/{name}", d.off_road_events,
                        note=f"lane departures in {len(d) / 50 / 60:.1f} min "
                             f"({d.resets} put back on the road); mean speed "
                             f"{d.v_eta.mean():.1f} m/s")


#: what each of paper 000's findings (``driving_findings``) compares
FINDING_NOTES = {
    "styles_far_apart": "both cross terms (Stan under Oliver's HMM and back) < 0.5",
    "models_closer_to_own_driver": "each model's sigma higher under its own driver's HMM",
    "calm_model_closer_than_sharp": "sigma(Stan's model | Stan) > sigma(Oliver's model | "
                                    "Oliver); paper: 0.911 > 0.487",
}


def _checks(table: pd.DataFrame, ctx: RunContext) -> None:
    """The paper's qualitative findings, as 1 (holds) or 0 (does not)."""
    for key, holds in driving_findings(table).items():
        ctx.results.add(f"finding/{key}", int(holds), paper=1, note=FINDING_NOTES[key])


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


def _driver_frames(study: DrivingStudy, drive, ctx: RunContext) -> None:
    """The driver's view along Stan's recorded drive (``view_frames`` frames over its
    first ``figure_seconds``), on the signals' timelines: the drive as a person saw it."""
    from hmmskill.worlds.driving import CarPhysics
    from hmmskill.worlds.driving.render import render_driver_view

    road = Road.random(study.road.build(), ctx.seed_for("road/stan"))
    car = study.car.build()
    physics = CarPhysics.from_spec(car)
    last = min(len(drive) - 1, int(study.figure_seconds / car.control_timestep))
    steps = np.unique(np.linspace(0, last, study.view_frames).round().astype(int))
    images = []
    try:
        for k in progress(steps, desc="the driver's view", unit="frame"):
            physics.set_state(float(drive.x[k]), float(drive.y[k]), float(drive.yaw[k]),
                              float(drive.v_eta[k]))
            images.append(render_driver_view(physics, road, height=180, width=240))
    finally:
        physics.free()
    ctx.recording.frames("driver_view", images, steps, seconds_per_step=car.control_timestep)


def _record(study: DrivingStudy, drives, symbols, encoder, hmms, ctx: RunContext) -> None:
    """Each drive on its own road (a view follows its car), its signals, its symbols and
    its score over time under each driver's HMM, all on ``step`` and ``sim_time``."""
    stride = study.record_stride
    car = study.car.build()
    dt = car.control_timestep
    for name, d in drives.items():
        road = Road.random(study.road.build(), ctx.seed_for(f"road/{name}"))
        median = road.polyline(ds=5.0, s_end=float(d.s.max()) + 100)
        ctx.recording.static(f"world/{name}/road", rr.LineStrips3D(
            [np.c_[median[:, 0], median[:, 1], np.zeros(len(median))]],
            colors=[[90, 90, 90]]))
        ctx.recording.static(f"world/{name}/car/body", rr.Boxes3D(
            half_sizes=[[car.body_length / 2, car.width / 2, 0.7]],
            colors=[COLOURS[name]]))
        # what the view that follows the car keeps in sight (invisible)
        half = np.array(FOLLOW_HALF_EXTENT)
        ctx.recording.static(f"world/{name}/car/frame", rr.Points3D(
            [-half, half], radii=0.01, colors=[[255, 255, 255, 0]]))
        steps = np.arange(0, len(d), stride)
        yaw = d.yaw[steps]
        quat = np.c_[np.cos(yaw / 2), np.zeros((len(steps), 2)), np.sin(yaw / 2)]
        ctx.recording.poses(f"world/{name}/car", np.c_[d.x[steps], d.y[steps],
                                                        np.full(len(steps), 0.7)],
                            quat, steps=steps, seconds_per_step=dt)
        for signal in ("delta", "pedal", "omega", "v_xi", "v_eta"):
            ctx.recording.series(f"signals/{signal}/{name}", getattr(d, signal)[steps],
                                 steps=steps, seconds_per_step=dt, color=COLOURS[name])
        window_steps = window_end_samples(len(symbols[name]), encoder.window,
                                          encoder.effective_hop)
        ctx.recording.series(f"hmm/symbols/{name}", symbols[name], steps=window_steps,
                             seconds_per_step=dt, color=COLOURS[name])
        for hmm_name in DRIVERS:
            scores, centres = subsequence_scores(hmms[hmm_name], symbols[name],
                                                 study.subsequence, encoder.effective_hop,
                                                 encoder.window)
            ctx.recording.series(f"hmm/window_loglik/{hmm_name}_hmm/{name}", scores,
                                 steps=centres, seconds_per_step=dt)
