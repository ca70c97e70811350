"""study=model_selection's two-sample test measures (issue 36, item 8): the recordings
it is given, its settings checks, and its rows at smoke scale, recomputed by hand."""

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from hmmskill.io.cache import ArrayCache
from hmmskill.two_sample import MIN_RECORDINGS
from studies._app.registry import register
from studies._app.run import RunContext, resolve
from studies.driving.drives import validation_references
from studies.driving.model_selection import (
    MEASURES,
    TEST_MEASURES,
    ModelSelectionStudy,
    road_recordings,
    run,
)
from studies.driving.models import train_model

ROOT = Path(__file__).resolve().parents[1]


def test_road_recordings_cut_each_road_into_consecutive_pieces():
    roads = np.arange(3 * 10 * 2, dtype=float).reshape(3, 10, 2)
    pieces = road_recordings(roads, 4)
    assert len(pieces) == 12
    assert [len(p) for p in pieces] == [3, 3, 2, 2] * 3
    for k, road in enumerate(roads):  # road by road, in order, nothing lost or shared
        np.testing.assert_array_equal(np.concatenate(pieces[4 * k:4 * k + 4]), road)
    assert len(road_recordings(list(roads) + [roads[0]], 1)) == 4  # whole roads
    with pytest.raises(ValueError, match=f"needs {MIN_RECORDINGS}"):
        road_recordings(roads[:1], 3)


def test_the_settings_refuse_too_few_or_too_short_pieces():
    assert ModelSelectionStudy().test_pieces * ModelSelectionStudy().validation_roads \
        >= MIN_RECORDINGS
    with pytest.raises(ValueError, match="study.test_pieces"):
        ModelSelectionStudy(validation_roads=1, test_pieces=3)
    with pytest.raises(ValueError, match="study.test_pieces"):
        ModelSelectionStudy(test_pieces=0)
    with pytest.raises(ValueError, match="longest window"):
        ModelSelectionStudy(validation_minutes=0.05, test_pieces=100)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("model_selection_test")
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config",
                      overrides=["study=model_selection", "scale=smoke"])
    study, _ = resolve(cfg)
    ctx = RunContext(tmp, 0, "smoke", ArrayCache(tmp / "cache"), None)
    run(study, ctx)
    rows = ctx.results.to_frame().set_index("quantity")
    return study, ctx, rows


def test_the_test_measures_are_known_before_deployment_and_oriented():
    assert MEASURES["test_effect"] == (1, True)  # larger: judged closer
    assert MEASURES["test_statistic"] == (-1, True)  # larger: differs more
    assert set(TEST_MEASURES) <= set(MEASURES)


def test_smoke_rows_are_the_test_of_the_validation_drives(smoke):
    study, ctx, rows = smoke
    value = lambda q: float(rows.loc[q, "reproduced"])  # noqa: E731
    for name in ("oliver", "stan"):
        for measure in TEST_MEASURES:
            assert -1 <= value(f"spearman/{name}/{measure}") <= 1
            assert f"pick_rank/{name}/{measure}" in rows.index
    # one candidate by hand: the driver's validation roads against the model's, in pieces
    prev, units = study.prev_states_grid[-1], study.hidden_units_grid[0]
    label = f"stan/s{prev}_h{units}"
    model = train_model(study, "stan", ctx, hidden_units=units, prev_states=prev)
    driver = [r.labels for r in validation_references(study, "stan", ctx)]
    assert len(driver) == study.validation_roads == len(model.arrays["validation_labels"])
    result = study.test.run(road_recordings(driver, study.test_pieces),
                            road_recordings(model.arrays["validation_labels"],
                                            study.test_pieces),
                            ctx.seed_for(f"test/{label}"))
    assert value(f"candidate/{label}/test_effect") == result.symmetric[0]
    assert value(f"candidate/{label}/test_statistic") == result.streams["z"].max()
    assert value(f"candidate/{label}/test_p_value") == result.p_value
    assert 0 < result.symmetric[0] < 1  # a model drives unlike its driver
    # best_measure keeps its earlier meaning; the test's measures have a row of their own
    means = {m: value(f"spearman/{m}") for m, (_, known) in MEASURES.items() if known}
    earlier = {m: v for m, v in means.items() if m not in TEST_MEASURES}
    assert rows.loc["best_measure", "reproduced"] == max(earlier, key=earlier.get)
    assert rows.loc["best_measure/with_test", "reproduced"] == max(means, key=means.get)
