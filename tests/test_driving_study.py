"""The driving study (paper 000, Table 2) at smoke scale, and its config checks."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from test_byod import error_chain, run_inprocess

from hmmskill.io.cache import ArrayCache
from hmmskill.io.recording import (
    blueprint_views,
    entities_outside_views,
    read_row_counts,
    read_series,
    selected_timeline,
    series_off_timeline,
)
from hmmskill.worlds.driving import DriveLog, Road, RoadSpec, drive, make_driver
from studies._app.registry import register
from studies._app.run import RunContext, resolve
from studies.driving.models import (
    SOUND_DEPARTURES,
    SOUND_SPEED_RATIO,
    train_model,
    validation_rank,
)
from studies.driving.settings import DrivingSettings

ROOT = Path(__file__).resolve().parents[1]


def run_app(*args, cwd):
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "studies", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def smoke_study(tmp_path, *overrides, study="driving", cache=None):
    """A study at smoke scale in tmp_path/run: its results table and its log. ``cache``:
    another run's cache, whose drives and models this one reuses where its settings
    give the same keys (a cache never changes a number: see the rerun test)."""
    cache = tmp_path / "cache" if cache is None else cache
    proc = run_app(f"study={study}", "scale=smoke", *overrides,
                   f"hydra.run.dir={tmp_path / 'run'}", f"cache_dir={cache}",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = pd.read_csv(tmp_path / "run" / "results.csv",
                       keep_default_na=False).set_index("quantity")
    return rows, (tmp_path / "run" / "study.log").read_text()


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("driving")
    proc = run_app("study=driving", "scale=smoke", f"hydra.run.dir={tmp / 'run'}",
                   f"cache_dir={tmp / 'cache'}", cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return tmp / "run"


def test_table2_has_unit_diagonal_and_smaller_cross_terms(smoke_run):
    rows = pd.read_csv(smoke_run / "results.csv", keep_default_na=False).set_index("quantity")
    value = lambda q: float(rows.loc[q, "reproduced"])  # noqa: E731
    assert value("sigma/oliver/oliver") == pytest.approx(1.0)
    assert value("sigma/stan/stan") == pytest.approx(1.0)
    assert value("sigma/stan/oliver") < 1.0 and value("sigma/oliver/stan") < 1.0
    for seq in ("oliver", "oliver_model", "stan", "stan_model"):
        for hmm in ("oliver", "stan"):
            assert f"sigma/{seq}/{hmm}" in rows.index
            assert rows.loc[f"sigma/{seq}/{hmm}", "paper"] != ""
            assert "bootstrap CI" in rows.loc[f"sigma/{seq}/{hmm}", "note"]
            low, high = (value(f"sigma/{seq}/{hmm}/ci_{end}") for end in ("low", "high"))
            assert f"[{low:.3f}, {high:.3f}]" in rows.loc[f"sigma/{seq}/{hmm}", "note"]
            assert low <= value(f"sigma/{seq}/{hmm}") <= high
    assert float(rows.loc["sigma/oliver_model/oliver", "paper"]) == 0.487
    for q in ("symbols/oliver", "rms/stan_model/delta", "offroad/oliver_model",
              "symmetric/oliver/stan", "finding/styles_far_apart"):
        assert q in rows.index
    # the third finding by the symmetric form, recomputed from its two rows
    assert value("finding/calm_model_closer_than_sharp/symmetric") == int(
        value("symmetric/stan/stan_model") > value("symmetric/oliver/oliver_model"))
    assert value("finding/calm_model_closer_than_sharp") == int(
        value("sigma/stan_model/stan") > value("sigma/oliver_model/oliver"))


def test_figures_and_recording(smoke_run):
    names = {p.name for p in (smoke_run / "figures").glob("*.png")}
    assert {"table2_heatmap.png", "fig6_oliver_commands.png", "fig7_stan_commands.png",
            "fig5_driver_view.png"} <= names
    counts = read_row_counts(smoke_run / "recording.rrd")
    for name in ("oliver", "oliver_model", "stan", "stan_model"):
        assert counts[f"/world/{name}/car"] > 10
        assert counts[f"/signals/delta/{name}"] == counts[f"/signals/pedal/{name}"] > 10
        assert f"/world/{name}/road" in counts
        for hmm in ("oliver_hmm", "stan_hmm"):  # a score over time under each driver's HMM
            assert counts[f"/hmm/window_loglik/{hmm}/{name}"] >= 2
    assert counts["/driver_view"] == 3  # frames along Stan's drive (smoke: 3)
    for name in ("oliver", "stan"):
        assert f"/hmm/training/{name}" in counts


def test_every_logged_entity_is_in_a_view_and_each_drive_has_a_view_following_its_car(
        smoke_run):
    from studies.driving import study as driving

    path = smoke_run / "recording.rrd"
    blueprint = driving.blueprint()
    assert entities_outside_views(path, blueprint) == []
    assert selected_timeline(blueprint) == "sim_time"
    assert series_off_timeline(path, blueprint) == []  # no view empty on that timeline
    views = {v[1]: v for v in blueprint_views(blueprint)}
    follow = {view.origin.strip("/") if hasattr(view, "origin") else None: view
              for view in blueprint.root_container.contents[0].contents[0].contents}
    for name in ("oliver", "oliver_model", "stan", "stan_model"):
        # each drive's view holds its road and its car, and its eye tracks the car's
        # frame: an invisible box around the car, so the car stays in sight and large
        assert views[f"world/{name}"][0] == "3D"
        eye = follow[f"world/{name}"].properties["EyeControls3D"]
        assert eye.tracking_entity.as_arrow_array().to_pylist() == [f"world/{name}/car/frame"]
        assert {f"/world/{name}/car/body", f"/world/{name}/car/frame"} <= set(
            read_row_counts(path))
    window_steps, _ = read_series(path, "hmm/window_loglik/stan_hmm/stan")
    sample_steps, _ = read_series(path, "signals/delta/stan")
    assert sample_steps[0] <= window_steps[0] and window_steps[-1] <= sample_steps[-1] + 5


def test_a_rerun_reuses_the_cached_drives(smoke_run, tmp_path):
    cache = smoke_run.parent / "cache"
    proc = run_app("study=driving", "scale=smoke", "study.render_view=false",
                   f"hydra.run.dir={tmp_path / 'again'}", f"cache_dir={cache}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    log = (tmp_path / "again" / "study.log").read_text()
    # source drives, test-road references and models; nothing driven again
    assert log.count("cache hit") == 6 and "min on a random road" not in log
    first = pd.read_csv(smoke_run / "results.csv")
    again = pd.read_csv(tmp_path / "again" / "results.csv")
    pd.testing.assert_frame_equal(first, again)


def test_drive_log_round_trips_through_arrays():
    road = Road.random(RoadSpec(length=2000), seed=3)
    log = drive(road, make_driver("stan"), 200, seed=4)
    back = DriveLog.from_arrays(log.to_arrays(prefix="x/"), prefix="x/")
    for name, value in log.to_arrays().items():
        np.testing.assert_array_equal(np.asarray(getattr(back, name)), value)


def test_the_subjects_are_the_library_presets():
    """The two subjects' parameters have one home, the library's presets."""
    from hmmskill.worlds.driving import driver_preset

    drivers = DrivingSettings().drivers
    assert list(drivers) == ["oliver", "stan"]
    for name, subject in drivers.items():
        assert subject.params.build() == driver_preset(name)
    assert (drivers["oliver"].hidden_units, drivers["oliver"].prev_states) == (32, 10)
    assert (drivers["stan"].hidden_units, drivers["stan"].prev_states) == (30, 2)


@pytest.mark.parametrize("override, message", [
    ("study.drivers.oliver.params.dead_band=-1", "dead_band must be >= 0, got -1.0"),
    ("study.drivers.oliver.params.steering_mode=wild", "steering_mode"),
    ("study.road.lane_width=-2", "study.road: "),
    ("study.drivers.stan.hidden_units=0", "study.drivers.stan.hidden_units must be > 0"),
    ("study.drivers.stan.params.reaction_time=0.2",
     "Key 'reaction_time' not in 'DriverParamsConfig'"),
    ("study.cascade.n_hidden=3", "study.cascade"),
    ("study.command_noise=[0.1]", "study.command_noise must be a pair (delta, P)"),
    ("study.validation_roads=0", "study.validation_roads must be > 0"),
])
def test_bad_driver_or_road_config_fails_before_work(tmp_path, override, message):
    """Composed and run as the app does, in this process (the command line's one error
    line and exit status are the next test's)."""
    with pytest.raises(Exception) as raised:
        run_inprocess(tmp_path, "driving", override)
    assert message in error_chain(raised.value)
    assert not (tmp_path / "cache").exists()
    assert not (tmp_path / "run" / "results.csv").exists()


def test_a_bad_driving_config_on_the_command_line_is_one_line_and_status_1(tmp_path):
    proc = run_app("study=driving", "scale=smoke", "study.validation_roads=0",
                   f"hydra.run.dir={tmp_path / 'run'}", f"cache_dir={tmp_path / 'cache'}",
                   cwd=tmp_path)
    assert proc.returncode == 1
    assert "error: study.validation_roads must be > 0" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "cache").exists()


def test_speed_ratio_rows_compare_each_model_with_its_driver_on_the_same_road(smoke_run):
    rows = pd.read_csv(smoke_run / "results.csv", keep_default_na=False).set_index("quantity")
    for name in ("oliver", "stan"):
        ratio = float(rows.loc[f"closed_loop/speed_ratio/{name}_model", "reproduced"])
        note = rows.loc[f"closed_loop/speed_ratio/{name}_model", "note"]
        model_speed, driver_speed = (float(v) for v in
                                     re.findall(r"([\d.]+) m/s", note))
        assert ratio == pytest.approx(model_speed / driver_speed, abs=0.01)
        departures = int(rows.loc[f"offroad/{name}_model", "reproduced"])
        sound = int(rows.loc[f"finding/{name}_model_sound", "reproduced"])
        # the finding from its two rows: the documented bounds, on the smoke's 1-min drive
        assert sound == int(ratio >= SOUND_SPEED_RATIO
                            and departures * 10 / 1.0 <= SOUND_DEPARTURES)
    log = (smoke_run / "study.log").read_text()
    assert "demonstrations done" in log  # the models trained on the perturbed drives


def test_the_committee_of_the_candidates_is_validated_as_one_more_candidate(tmp_path,
                                                                          smoke_run):
    rows, log = smoke_study(tmp_path, "study.committee=true",
                            "study.demonstrations.brake_stop_rate=3", "study.render_view=false",
                            cache=smoke_run.parent / "cache")
    for name in ("oliver", "stan"):
        note = rows.loc[f"cascade/{name}_model/chosen_candidate", "note"]
        tried = re.findall(r"(#\w+): (\d+) off-road, speed ([\d./]+)x", note)
        assert [label for label, *_ in tried] == ["#1", "#2", "#committee"]
        # the kept candidate recomputed from how each drove the two 0.5-min roads
        ranks = [(*validation_rank([float(r) for r in speeds.split("/")], int(ev), 0.5), k)
                 for k, (_, ev, speeds) in enumerate(tried)]
        chosen = int(rows.loc[f"cascade/{name}_model/chosen_candidate", "reproduced"])
        assert chosen == 1 + min(ranks)[-1]
        assert re.search(r"the committee of the 2 networks drives the validation roads?: "
                         rf".* of {name}'s", log)


def test_dagger_adds_the_states_the_model_visits(tmp_path, smoke_run):
    _, log = smoke_study(tmp_path, "study.dagger_iterations=1", "study.model_candidates=1",
                         "study.render_view=false", cache=smoke_run.parent / "cache")
    counts = [int(n) for n in re.findall(r"DAgger iteration 1: (\d+) samples",
                                                       log)]
    assert len(counts) == 2 and all(n > 2000 for n in counts)  # train_samples at smoke


def test_model_selection_correlates_every_measure_with_fidelity(tmp_path, smoke_run):
    rows, _ = smoke_study(tmp_path, study="model_selection", cache=smoke_run.parent / "cache")
    labels = {q.split("/")[1] + "/" + q.split("/")[2] for q in rows.index
              if q.startswith("candidate/")}
    assert len(labels) == 8  # 2 drivers x 2 previous-state sizes x 2 unit counts
    from scipy.stats import spearmanr

    from studies.driving.model_selection import MEASURES, TOP_PICKS

    value = lambda q: float(rows.loc[q, "reproduced"])  # noqa: E731
    means = {}
    for measure, (sign, _) in MEASURES.items():
        per_driver = []
        for name in ("oliver", "stan"):
            mine = sorted(label for label in labels if label.startswith(f"{name}/"))
            judged = np.array([sign * value(f"candidate/{label}/{measure}") for label in mine])
            fidelity = np.array([value(f"candidate/{label}/fidelity") for label in mine])
            # the Spearman, the pick and its rank recomputed from the candidates' own rows
            rho = spearmanr(judged, -fidelity).statistic
            assert value(f"spearman/{name}/{measure}") == pytest.approx(rho, nan_ok=True)
            pick = int(np.argmax(judged))
            assert rows.loc[f"pick/{name}/{measure}", "reproduced"] == mine[pick]
            rank = 1 + int((fidelity < fidelity[pick]).sum())
            assert value(f"pick_rank/{name}/{measure}") == rank
            if measure == "sigma":
                assert value(f"finding/sigma_pick_in_top_{TOP_PICKS}/{name}") == (
                    rank <= TOP_PICKS)
            assert value(f"finding/{measure}/pick_in_top_{TOP_PICKS}/{name}") == (
                rank <= TOP_PICKS)
            assert value(f"finding/{measure}/orders_positively/{name}") == (rho > 0)
            per_driver.append(rho)
        means[measure] = np.mean(per_driver)
        assert value(f"spearman/{measure}") == pytest.approx(means[measure], nan_ok=True)
    before = {m: r for m, r in means.items() if MEASURES[m][1]}
    assert max(before.values()) == before[rows.loc["best_measure", "reproduced"]]
    # the offline metrics of one prediction: a mean square bounds the squared mean
    # (Jensen; breaks if the two are swapped or scaled apart), shares stay shares
    for label in labels:
        assert value(f"candidate/{label}/mse") >= value(f"candidate/{label}/mae") ** 2
        for share in ("thresholded_relative_error", "quantized_error"):
            assert 0 <= value(f"candidate/{label}/{share}") <= 1
    assert (tmp_path / "run" / "figures" / "model_selection.png").is_file()


class _TestRoadMoved:
    """A RunContext whose test road for ``name`` has another seed; all else is the same."""

    def __init__(self, ctx, name):
        self.ctx, self.moved = ctx, f"road/{name}_model"

    def seed_for(self, purpose):
        return self.ctx.seed_for(purpose + ("/moved" if purpose == self.moved else ""))

    def __getattr__(self, attribute):
        return getattr(self.ctx, attribute)


def test_the_kept_candidate_does_not_change_when_only_the_test_road_changes(tmp_path):
    """The candidates are chosen on the validation roads: the test road is never seen."""
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "study=driving", "scale=smoke", "study.drive_minutes=0.5",
            "study.train_samples=600", "study.validation_minutes=0.3"])
    study, _ = resolve(cfg)
    ctx = RunContext(tmp_path, 3, "smoke", ArrayCache(tmp_path / "cache"), None)
    here = train_model(study, "oliver", ctx)
    moved = train_model(study, "oliver", _TestRoadMoved(ctx, "oliver"))
    assert not np.array_equal(here.test.x, moved.test.x)  # another road was driven
    assert not np.array_equal(here.reference.x, moved.reference.x)
    for kept in ("chosen", "validation", "validation_labels", "train_rms",
                 "held_out_predictions"):
        np.testing.assert_array_equal(here.arrays[kept], moved.arrays[kept])
    assert len(here.arrays["validation"]) == study.model_candidates


def test_validation_rank_puts_candidates_sound_on_every_road_first():
    rank = validation_rank
    # Sound (>= 0.8 of the speed everywhere, <= 2 departures per 10 min) beats faster
    # and closer to the driver's speed with more departures, and beats a stall on one road.
    assert rank([0.85, 0.9], 1, 10) < rank([1.0, 1.0], 5, 10)
    assert rank([0.85, 0.85], 3, 10) < rank([1.0, 0.3], 0, 10)
    # Departures count per 10 minutes of validation driving.
    assert rank([1.0, 1.0], 4, 10)[0] is False and rank([1.0, 1.0], 4, 5)[0] is True
    # Among the unsound: fewer slow roads, then fewer departures, then speed.
    assert rank([0.9, 0.9], 9, 10) < rank([0.7, 1.0], 0, 10) < rank([0.7, 0.7], 0, 10)
    assert rank([1.0, 1.0], 5, 10) < rank([1.0, 1.0], 6, 10)
    assert rank([0.95, 1.0], 1, 10) < rank([0.9, 0.9], 1, 10)
    # at exactly 0.8 a road is not slow; closeness is the mean distance from the
    # driver's speed, either side
    assert rank([0.8, 0.8], 0, 10)[:3] == (False, 0, 0)
    assert rank([0.9, 1.1], 0, 10)[3] == pytest.approx(0.1)
