"""Recordings a person would want to replay (issue 13): every logged entity in a view.

Each study's recording is read back and every entity it logs must be included by some
view of the study's blueprint that can draw it (a time series in a time-series view,
3D geometry in a 3D view), on the timeline of the signals it belongs beside.
(The driving study's recording is checked with the driving study.)
"""

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from hydra import compose, initialize_config_dir
from test_byod import FAST, ROOT, run_inprocess

from hmmskill.examples import write_examples
from hmmskill.io.recording import (
    Recording,
    entities_outside_views,
    logged_entities,
    selected_timeline,
    series_off_timeline,
    series_view,
)
from studies._app.registry import all_studies, register
from studies._app.run import resolve

STUDIES = {
    "toy": [],
    "sm2_cartesian": [],
    "sm2_joint": [],
    "validate": ["data.source=ex/demos", "+data.compare.policy=ex/rollouts",
                 "study.n_boot=20"],
    "rank": ["data.source=ex/operations", "data.labels=ex/labels.csv",
             "data.good=[smooth]"],
}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    root = tmp_path_factory.mktemp("recordings")
    write_examples(root / "ex", n_demos=4, n_rollouts=3, n_other=2, seconds=20,
                   n_operations=8, n_sluggish=2)
    return root


@pytest.mark.parametrize("study", list(STUDIES))
def test_every_logged_entity_is_in_a_view_that_draws_it(workdir, study, sm2_smoke_runs):
    if study.startswith("sm2_"):  # the session's smoke runs (the same settings as FAST)
        run = sm2_smoke_runs[study.removeprefix("sm2_")][0]
    else:
        folder = workdir / study
        folder.mkdir()
        (folder / "ex").symlink_to(workdir / "ex")
        run = run_inprocess(folder, study, f"cache_dir={workdir / 'cache'}", *STUDIES[study])
    path = run / "recording.rrd"
    entities = logged_entities(path)
    assert len(entities) >= 3
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        settings, _ = resolve(compose(config_name="config",
                                      overrides=[f"study={study}", *FAST, *STUDIES[study]]))
    module = all_studies()[study]
    for blueprint in (module.blueprint(settings), module.blueprint()):  # run's, generic
        assert entities_outside_views(path, blueprint) == []
        # every time series is on the timeline the blueprint opens the viewer at, so no
        # view is empty there (curves over iterations or ranks are static bar charts)
        assert selected_timeline(blueprint) is not None
        assert series_off_timeline(path, blueprint) == []
    if study == "toy":
        check_toy_windows_beside_samples(path)


def check_toy_windows_beside_samples(path):
    """The per-window scores sit at their windows' samples on the signals' timeline."""
    def steps(entity):
        reader = rr.chunk.RrdReader(str(path))
        return np.concatenate([c.to_record_batch().column("step").to_numpy()
                               for c in reader.stream().filter(content=entity).to_chunks()])

    samples = steps("/signals/stochastic/system_fresh")
    windows = steps("/hmm/window_loglik/system_fresh")
    assert len(windows) >= 2 and windows.min() > 0
    assert windows.max() > 0.5 * samples.max()  # spread over the run, not 0, 1, 2, ...
    assert windows.max() < samples.max()
    assert np.all(np.diff(windows) > 1)


def test_the_timeline_check_finds_a_series_its_views_cannot_plot(tmp_path):
    path = tmp_path / "r.rrd"
    with Recording(path, "t", "t") as recording:
        recording.series("signals/a", [1.0, 2.0])
        recording.series("hmm/training", [1.0, 2.0], timeline="iteration")
        recording.training_curve("hmm/curve", [-10.0, -4.0, -3.0])
    on_step = rrb.Blueprint(rrb.TimeSeriesView(origin="/"), rrb.TimePanel(timeline="step"))
    assert series_off_timeline(path, on_step) == ["hmm/training"]
    assert series_off_timeline(path, rrb.Blueprint(rrb.TimeSeriesView(origin="/"))) == [
        "hmm/training", "signals/a"]  # no timeline selected: the viewer's guess
    assert logged_entities(path)["hmm/curve"] == {"archetypes": {"BarChart"},
                                                  "timelines": set()}


def test_the_check_finds_an_entity_no_view_shows(tmp_path):
    path = tmp_path / "r.rrd"
    with Recording(path, "t", "t") as recording:
        recording.series("signals/a", [1.0, 2.0])
        recording.series("hidden/b", [1.0, 2.0])
        recording.series("world/c", [1.0, 2.0])  # a scalar under a 3D view's origin
        recording.static("world/box", rr.Boxes3D(half_sizes=[[1, 1, 1]]))
    blueprint = rrb.Blueprint(rrb.Horizontal(
        rrb.TimeSeriesView(origin="signals"), rrb.Spatial3DView(origin="world"),
        rrb.TimeSeriesView(origin="/", contents=["+ $origin/**", "- hidden/**"])))
    assert entities_outside_views(path, blueprint) == ["hidden/b"]
    blueprint = rrb.Blueprint(rrb.Horizontal(
        rrb.TimeSeriesView(origin="signals"), rrb.Spatial3DView(origin="world")))
    assert entities_outside_views(path, blueprint) == ["hidden/b", "world/c"]


def test_a_legend_gets_room_above_the_data_it_would_cover(tmp_path):
    """On close, each time-series view's value axis spans its own series (an excluded
    one, the toy's diverging model 1, does not stretch it) plus one legend row per
    series on top; a crowded view shows no legend; a view with its own axis keeps it."""
    from hmmskill.io.recording import (
        LEGEND_ROW,
        MAX_LEGEND_ROWS,
        PLOT_HEIGHT,
        legend_room,
    )

    own_axis = rrb.TimeSeriesView(origin="c", name="own", axis_y=rrb.ScalarAxis(range=(0, 9)))
    blueprint = rrb.Blueprint(rrb.Vertical(
        series_view("a", "two series", contents=["+ $origin/**", "- $origin/diverges"]),
        series_view("b", "crowded"), own_axis))
    with Recording(tmp_path / "r.rrd", "t", "r", blueprint=blueprint) as recording:
        recording.series("a/low", [0.5, 0.6, np.nan])
        recording.series("a/high", [0.55, 0.75])
        recording.series("a/diverges", [0.0, 6e5])
        for k in range(MAX_LEGEND_ROWS + 1):
            recording.series(f"b/{k}", [k, k + 1.0])
        recording.series("c/x", [100.0])
    assert recording.extents["a/low"] == (0.5, 0.6)
    views = {v.name: v for v in legend_room(blueprint, recording.extents).root_container.contents}
    [[low, high]] = views["two series"].properties["ScalarAxis"].range.as_arrow_array().to_pylist()
    share = (2 * LEGEND_ROW + 12) / PLOT_HEIGHT  # of the plot, above the highest value
    assert low == pytest.approx(0.5 - 0.05 * 0.25)
    assert (high - 0.75) / (high - low) == pytest.approx(share / (1 + 0.05 * (1 - share)), rel=0.05)
    assert views["crowded"].properties["PlotLegend"].visible.as_arrow_array().to_pylist() == [False]
    [[zero, nine]] = views["own"].properties["ScalarAxis"].range.as_arrow_array().to_pylist()
    assert (zero, nine) == (0, 9)
