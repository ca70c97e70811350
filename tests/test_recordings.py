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
from test_byod import run_inprocess

from hmmskill.examples import write_examples
from hmmskill.io.recording import Recording, entities_outside_views, logged_entities
from studies.config import study_modules

STUDIES = {
    "toy": [],
    "sm2_cartesian": [],
    "sm2_joint": [],
    "validate": ["study.data.source=ex/demos", "+study.data.compare.policy=ex/rollouts",
                 "study.n_boot=20"],
    "rank": ["study.data.source=ex/operations", "study.data.labels=ex/labels.csv",
             "study.data.good=[smooth]"],
}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    root = tmp_path_factory.mktemp("recordings")
    write_examples(root / "ex", n_demos=4, n_rollouts=3, n_other=2, seconds=20,
                   n_operations=8, n_sluggish=2)
    return root


@pytest.mark.parametrize("study", list(STUDIES))
def test_every_logged_entity_is_in_a_view_that_draws_it(workdir, study):
    folder = workdir / study
    folder.mkdir()
    (folder / "ex").symlink_to(workdir / "ex")
    run = run_inprocess(folder, study, f"cache_dir={workdir / 'cache'}", *STUDIES[study])
    path = run / "recording.rrd"
    entities = logged_entities(path)
    assert len(entities) >= 3
    assert entities_outside_views(path, study_modules()[study].blueprint()) == []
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
