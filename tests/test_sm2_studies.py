"""The three SM^2 studies of paper 001: data round trip, online update, monitor, and the
real app at smoke scale (sharing one simulation cache)."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # nothing here renders; dm_control wants a GL

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from hmmskill.io.recording import read_bars, read_row_counts  # noqa: E402
from hmmskill.metrics import iterations_to_converge, roc_auc  # noqa: E402
from hmmskill.monitor import (  # noqa: E402
    DETECTORS,
    alarm_starts,
    score_alarms,
    window_end_samples,
)
from hmmskill.worlds.sm2 import record_operation  # noqa: E402
from hmmskill.worlds.sm2.io import from_arrays, to_arrays  # noqa: E402
from studies import sm2  # noqa: E402
from studies._app.config import EncoderConfig  # noqa: E402
from studies.sm2.schema import (
    Sm2Cartesian,  # noqa: E402
    Sm2Joint,  # noqa: E402
)

SPACES = ("cartesian", "joint", "velocity")
FIGURES = {"cartesian": 8, "joint": 9, "velocity": 10}
N_SMOKE = 14


def test_operations_survive_the_array_round_trip():
    operations = [record_operation(i, seed=3) for i in range(2)]
    arrays = to_arrays(operations)
    assert all(isinstance(v, np.ndarray) and v.dtype != object for v in arrays.values())
    back = from_arrays(arrays)
    assert len(back) == 2
    for op, copy in zip(operations, back):
        for name, value in vars(op).items():
            other = getattr(copy, name)
            if isinstance(value, np.ndarray):
                assert other.shape == value.shape and np.array_equal(other, value), name
            else:
                assert other == value, name
    arrays["format_version"] = np.array(99)
    with pytest.raises(ValueError, match="format_version 99"):
        from_arrays(arrays)


def test_online_fed_everything_in_one_step_equals_batch_training():
    rng = np.random.default_rng(0)
    symbols = [rng.integers(0, 16, size=int(n)) for n in rng.integers(20, 40, size=8)]
    study = Sm2Cartesian(online_batch=len(symbols),
                         encoder=EncoderConfig(window=16, hop=8, n_levels=16))
    (n_seen, online), = list(sm2.online_models(study, 16, symbols, seed=5))
    batch = study.hmm.build(16, 5).fit(symbols, n_iter=1, floor=study.hmm.floor)
    assert n_seen == len(symbols)
    np.testing.assert_allclose(online.transmat_, batch.transmat_, rtol=1e-10)
    np.testing.assert_allclose(online.emissionprob_[0], batch.emissionprob_[0], rtol=1e-10)
    # One by one the counts accumulate over every arrival, and the model differs.
    one_by_one = list(sm2.online_models(Sm2Cartesian(
        encoder=EncoderConfig(window=16, hop=8, n_levels=16)), 16, symbols, seed=5))
    assert [n for n, _ in one_by_one] == list(range(1, len(symbols) + 1))
    final = one_by_one[-1][1]
    assert final.stats_.n_sequences == len(symbols)
    assert not np.allclose(final.emissionprob_[0], batch.emissionprob_[0])


def test_monitor_counts_detections_delays_and_false_alarms():
    flags = np.array([0, 1, 1, 0, 0, 1, 0, 1], bool)
    assert alarm_starts(flags).tolist() == [1, 5, 7]
    ends = window_end_samples(8, window=16, hop=8)
    assert ends.tolist() == [15, 23, 31, 39, 47, 55, 63, 71]
    # Alarms end at samples 23, 55 and 71; onsets at 20 (alarm 3 samples later),
    # 60 (alarm 11 later) and 0 (nothing within 10 samples).
    hit, delays, false = score_alarms(ends[[1, 5, 7]], [20, 60, 0], 10)
    assert hit.tolist() == [True, False, False] and delays == [3] and false == 2
    hit, delays, false = score_alarms(ends[[1]], [], 10)
    assert hit.size == 0 and false == 1


def test_iterations_to_converge_is_the_first_within_the_fraction():
    curve = np.array([-100.0, -60.0, -52.0, -50.5, -50.2, -50.0])
    # Gaps to the final value after k = 1 .. 5 updates: 10, 2, 0.5, 0.2, 0 (rise 50).
    assert iterations_to_converge(curve, 0.005) == 4  # 0.2 <= 0.25
    assert iterations_to_converge(curve, 0.01) == 3  # 0.5 <= 0.5
    assert iterations_to_converge(curve, 0.05) == 2  # 2 <= 2.5
    assert iterations_to_converge(curve, 0.5) == 1


def test_bad_settings_fail_naming_the_field():
    with pytest.raises(ValueError, match="study.rank_by"):
        Sm2Cartesian(rank_by="median")
    with pytest.raises(ValueError, match="study.encoder.layout"):
        Sm2Joint(encoder=EncoderConfig(layout="joined"))
    with pytest.raises(ValueError, match="study.hmm.floor"):
        Sm2Cartesian(encoder=EncoderConfig(n_levels=20000))
    with pytest.raises(ValueError, match="study.quality_mix"):
        Sm2Cartesian(quality_mix=[0.5, 0.5, 0.5])


@pytest.fixture(scope="module")
def runs(sm2_smoke_runs):
    """The three studies at smoke scale, one after the other, sharing one cache."""
    return sm2_smoke_runs


def results(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "results.csv").set_index("quantity")


@pytest.mark.parametrize("space", SPACES)
def test_study_writes_scores_results_figures_and_recording(runs, space):
    folder, _ = runs[space]
    scores = pd.read_csv(folder / "scores.csv")
    assert list(scores.columns[:3]) == ["trajectory", "score", "quality"]
    assert scores.trajectory.tolist() == list(range(1, N_SMOKE + 1))
    assert set(scores.quality) <= {"smooth", "sluggish", "mistaken"}
    np.testing.assert_allclose(scores.score_per_symbol * scores.n_symbols, scores.score_total)
    table = results(folder)
    best, worst = int(table.loc["best", "reproduced"]), int(table.loc["worst", "reproduced"])
    assert best == scores.trajectory[scores.score.idxmax()]
    assert worst == scores.trajectory[scores.score.idxmin()]
    assert str(table.loc["best", "paper"]) == {"cartesian": "95", "joint": "77",
                                               "velocity": "49"}[space]
    # the convergence rows from the training curve the recording holds
    # the training log-likelihood's rise from the initial model, per iteration
    curve = read_bars(folder / "recording.rrd", "hmm/training/loglik")
    assert len(curve) == 9 and curve[0] == 0  # the initial model and 8 smoke iterations
    assert table.loc["iterations_to_converge", "reproduced"] == iterations_to_converge(
        curve, 0.01)
    assert table.loc["loglik_rise_at_6", "reproduced"] == pytest.approx(
        (curve[6] - curve[0]) / (curve[-1] - curve[0]), rel=1e-12)
    assert np.all(np.diff(curve) > 0)  # Baum-Welch: every iteration gains
    for quantity in ("auc/total", "auc/per_symbol", f"online/spearman_after_{N_SMOKE}",
                     "monitor/detection_rate", "monitor/false_alarms_per_minute"):
        assert quantity in table.index
    assert table.loc["replay/max_z_error_m", "reproduced"] == 0.0
    figures = {p.name for p in (folder / "figures").glob("*.png")}
    corrected = OmegaConf.load(folder / ".hydra" / "config.yaml").study.correction.enabled
    assert figures == {f"fig7_convergence_{space}.png",
                       f"fig{FIGURES[space]}_scores_{space}.png", "fig4_5_typical.png",
                       "online_convergence.png", "monitor_example.png",
                       "monitor_operating_curve.png"} | (
                           {"correction_example.png"} if corrected else set())
    recording = folder / "recording.rrd"
    assert recording.stat().st_size < 5e6
    counts = read_row_counts(recording)
    n_replay = counts["/signals/z/replay"]
    assert n_replay > 100
    assert counts["/world/replay/palm"] == n_replay  # one pose per logged sample
    for entity in ("/signals/vz/best", "/signals/z/worst", "/world/worst/link4",
                   "/hmm/log_increment/replay", "/hmm/training/loglik",
                   "/hmm/convergence/best", "/online/spearman", "/scores/total"):
        assert counts.get(entity, 0) > 0, entity
    symbols = "/hmm/symbol/replay/j7" if space == "joint" else "/hmm/symbol/replay"
    assert counts[symbols] == counts["/hmm/log_increment/replay"]
    assert counts["/hmm/monitor/worst"] == counts["/hmm/log_increment/worst"]


@pytest.mark.parametrize("space", SPACES)
def test_monitor_rows_per_encoding_and_detector_and_the_length_controlled_auc(runs, space):
    folder, _ = runs[space]
    table = results(folder).reproduced
    monitor = OmegaConf.load(folder / ".hydra" / "config.yaml").study.monitor
    assert monitor.detector in DETECTORS
    labels = {"paper_encoding", *monitor.encodings, monitor.encoding}
    for label in labels:
        for name in DETECTORS:
            assert np.isfinite(float(table[f"monitor/{label}/{name}/window_auc"])), label
    for what in ("window_auc", "detection_rate", "false_alarms_per_minute"):
        kept = float(table[f"monitor/{monitor.encoding}/{monitor.detector}/{what}"])
        assert float(table[f"monitor/{what}"]) == pytest.approx(kept, nan_ok=True)
        assert f"monitor/baseline/{what}" in table.index
    # the residual AUC recomputed from scores.csv with numpy's line fit
    scores = pd.read_csv(folder / "scores.csv")
    line = np.polyval(np.polyfit(scores.n_symbols, scores.score_total, 1), scores.n_symbols)
    smooth = (scores.quality == "smooth").to_numpy()
    assert float(table["auc/length_controlled/residual"]) == pytest.approx(
        roc_auc((scores.score_total - line).to_numpy(), smooth), abs=1e-9)
    assert "auc/length_controlled" in table.index


@pytest.mark.parametrize("space", ["cartesian", "velocity"])
def test_correction_simulates_exactly_the_operations_the_held_out_monitor_alarmed_in(
        runs, space):
    folder, _ = runs[space]
    scores = pd.read_csv(folder / "scores.csv").set_index("trajectory")
    corrected = pd.read_csv(folder / "correction.csv").set_index("trajectory")
    alarmed = scores.monitor_alarms.loc[corrected.index] > 0
    assert (corrected.simulated == alarmed).all()
    # an operation run as recorded keeps its recorded outcome
    same = corrected[~corrected.simulated]
    assert (same.corrected_duration == same.raw_duration).all()
    table = results(folder).reproduced
    assert int(table["correction/simulated"]) == int(corrected.simulated.sum())


def test_the_joint_study_reports_the_codebook_paper_000_allows(runs):
    table = results(runs["joint"][0]).reproduced
    chosen = int(table["budget/levels"])
    n_windows = int(pd.read_csv(runs["joint"][0] / "scores.csv").n_symbols.sum())
    sizes = {int(q.split("_")[1].split("/")[0]): int(v) for q, v in table.items()
             if q.startswith("budget/levels_")}
    assert sizes == {m: Sm2Joint().hmm.build([m] * 7, 0).free_parameters() for m in sizes}
    assert sizes[chosen] * 10 <= n_windows  # within the budget
    assert all(sizes[m] * 10 > n_windows for m in sizes if m > chosen)  # the largest
    for quantity in ("budget/auc/total", "budget/monitor/window_auc"):
        assert np.isfinite(float(table[quantity]))


def test_the_three_studies_share_one_simulation(runs):
    logs = [text for _, text in runs.values()]
    assert "cached: sm2_operations" in logs[0]
    assert all("cache hit: sm2_operations" in text for text in logs[1:])
    first = [pd.read_csv(folder / "scores.csv") for folder, _ in runs.values()]
    assert all(f.quality.tolist() == first[0].quality.tolist() for f in first)


def test_sluggish_operations_rank_below_smooth_ones(runs):
    folder, _ = runs["cartesian"]
    table = results(folder)
    scores = pd.read_csv(folder / "scores.csv")
    assert (scores.quality == "sluggish").any() and (scores.quality == "smooth").any()
    # Checked on seeds 0-5: total 1.0 and per-symbol >= 0.87 on every one.
    assert table.loc["auc/total/vs_sluggish", "reproduced"] > 0.9
    assert table.loc["auc/per_symbol/vs_sluggish", "reproduced"] > 0.7
    by_quality = scores.groupby("quality").score.median()
    assert by_quality["smooth"] > by_quality["sluggish"]
    assert scores.quality[scores.score.idxmax()] == "smooth"


@pytest.mark.parametrize("space", ["cartesian", "velocity"])
def test_sluggish_rows_are_recomputed_from_the_executed_operations(runs, space):
    folder, _ = runs[space]
    table = results(folder).reproduced
    executed = pd.read_csv(folder / "sluggish.csv")
    assert sorted(executed["index"]) == list(range(N_SMOKE))  # each op held out once
    smooth = executed.raw_duration[executed.quality == "smooth"].median()
    slow = executed[executed.quality == "sluggish"]
    assert float(table["sluggish/duration_ratio"]) == pytest.approx(
        slow.duration.mean() / smooth, rel=1e-12)
    assert float(table["sluggish/raw/duration_ratio"]) == pytest.approx(
        slow.raw_duration.mean() / smooth, rel=1e-12)
    # an operation the executor never took over runs exactly as recorded
    untouched = executed[~executed.simulated]
    assert (untouched.duration == untouched.raw_duration).all()
    assert (untouched.taken_over == 0).all()
