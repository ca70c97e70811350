"""Own data: metrics, example files, and the validate and rank studies on files.

The studies run on files generated from known processes: the README's command in a
subprocess, everything else in-process through ``run_study`` (the same code path
without the interpreter's start-up), each bad input checked to fail before any
training with the file named and no ``results.csv``.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # other studies' worlds import dm_control

import subprocess
import sys
from itertools import product
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict

from hmmskill.examples import (
    EXPERT,
    OTHER,
    blend,
    operation,
    write_examples,
)
from hmmskill.hmm import DiscreteHMM
from hmmskill.io.recording import logged_entities, read_row_counts
from hmmskill.io.trajectories import TrajectoryError, load_trajectory, save_trajectory
from hmmskill.metrics import parameter_budget, roc_auc
from hmmskill.similarity import split_subsequences, stochastic_similarity
from studies._app.registry import register
from studies._app.run import RunContext, resolve, run_study

ROOT = Path(__file__).resolve().parents[1]
FAST = ["scale=smoke", "study.hmm.n_iter=8"]


# --- metrics --------------------------------------------------------------------------


def brute_force_auc(scores, positive):
    pos, neg = scores[positive], scores[~positive]
    wins = [1.0 if p > n else 0.5 if p == n else 0.0 for p, n in product(pos, neg)]
    return float(np.mean(wins))


@pytest.mark.parametrize("seed", range(6))
def test_roc_auc_equals_brute_force_with_ties(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    scores = rng.integers(0, 5, n).astype(float)  # few values: many ties
    positive = rng.random(n) < 0.5
    positive[:2] = [True, False]
    assert roc_auc(scores, positive) == pytest.approx(brute_force_auc(scores, positive))


def test_roc_auc_extremes_and_errors():
    assert roc_auc([3.0, 2.0, 1.0], np.array([True, True, False])) == 1.0
    assert roc_auc([1.0, 2.0, 3.0], np.array([True, True, False])) == 0.0
    assert roc_auc([1.0, 1.0], np.array([True, False])) == 0.5
    with pytest.raises(ValueError, match="both classes"):
        roc_auc([1.0, 2.0], np.array([True, True]))
    with pytest.raises(ValueError, match="boolean"):
        roc_auc([1.0, 2.0], np.array([1, 0]))


def fitted_hmm(n_symbols=6, seed=0):
    rng = np.random.default_rng(seed)
    seqs = [rng.integers(0, n_symbols, 30) for _ in range(4)]
    return DiscreteHMM(4, n_symbols, random_state=seed).fit(seqs, n_iter=5), seqs


def test_free_parameters_counted_by_hand():
    # Bakis, 5 states, jumps <= 2: rows allow 3, 3, 3, 2, 1 -> 7 free; start fixed.
    assert DiscreteHMM(5, 16).free_parameters() == 7 + 5 * 15
    assert DiscreteHMM(5, [16, 8]).free_parameters() == 7 + 5 * 15 + 5 * 7
    assert DiscreteHMM(3, 4, topology="ergodic").free_parameters() == 2 + 3 * 2 + 3 * 3
    assert parameter_budget(82, 820, 10) is None
    message = parameter_budget(82, 819, 10)
    assert "82 free HMM parameters for 819 symbols" in message and "820" in message


# --- example files --------------------------------------------------------------------


def test_examples_are_deterministic_and_sluggish_operations_are_longer(tmp_path):
    a, states_a = EXPERT.sample(50, np.random.default_rng(1))
    b, states_b = EXPERT.sample(50, np.random.default_rng(1))
    assert np.array_equal(a, b) and np.array_equal(states_a, states_b)
    assert a.shape == (50 * EXPERT.segment, 2)
    half = blend(EXPERT, OTHER, 0.5)
    assert np.allclose(half.transmat, (EXPERT.transmat + OTHER.transmat) / 2)
    rng = np.random.default_rng(2)
    smooth = [len(operation(rng, False)[0]) for _ in range(5)]
    sluggish = [len(operation(rng, True)[0]) for _ in range(5)]
    assert min(sluggish) > max(smooth)
    folders = write_examples(tmp_path, n_demos=2, n_rollouts=2, n_other=2, seconds=4,
                             n_operations=4, n_sluggish=1)
    labels = pd.read_csv(folders["labels"])
    assert sorted(labels.label) == ["sluggish", "smooth", "smooth", "smooth"]
    assert len(list(folders["demos"].glob("*.csv"))) == 2
    demo = load_trajectory(folders["demos"] / "demo_001.csv", time_column="time")
    assert demo.columns == ("steer", "pedal") and demo.sample_rate == pytest.approx(50)


# --- running the studies --------------------------------------------------------------


def run_inprocess(cwd: Path, study: str, *overrides):
    """Compose and run one study as the app does, in ``cwd/run``; returns the run dir."""
    register()
    run_dir = cwd / "run"
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", return_hydra_config=True,
                      overrides=[f"study={study}", *FAST, f"hydra.run.dir={run_dir}",
                                 f"cache_dir={cwd / 'cache'}", *overrides])
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(run_dir)
    HydraConfig.instance().set_config(cfg)
    job = cfg.copy()
    with open_dict(job):
        del job["hydra"]
    run_dir.mkdir(parents=True, exist_ok=True)
    old = Path.cwd()
    os.chdir(cwd)  # paths in config are relative to the current directory
    try:
        run_study(job)
    finally:
        os.chdir(old)
    return run_dir


def error_chain(exc: BaseException) -> str:
    """An exception's message and those of its causes, as Hydra prints them."""
    messages = []
    while exc is not None:
        messages.append(str(exc))
        exc = exc.__cause__ or exc.__context__
    return "\n".join(messages)


def run_app(*args, cwd):
    env = dict(os.environ, MUJOCO_GL="egl", HYDRA_FULL_ERROR="0", XDG_CONFIG_HOME=str(cwd / ".config"),
               XDG_DATA_HOME=str(cwd / ".data"))
    return subprocess.run([sys.executable, "-m", "studies", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def results(run_dir: Path) -> pd.Series:
    table = pd.read_csv(run_dir / "results.csv")
    return table.set_index("quantity")["value"]


def test_validate_readme_command_sigma_near_one_for_the_same_hmm(styles):
    proc = run_app("study=validate", "scale=smoke", "data.source=demos/*.csv",
                   "+data.compare.policy=fresh/*.csv", "+data.compare.other=other",
                   "hydra.run.dir=run_validate", cwd=styles)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = styles / "run_validate"
    r = results(run)
    assert float(r["sigma/source"]) == pytest.approx(1.0)
    assert float(r["sigma/policy"]) > 0.7
    # Seeds 7-9 give fresh 0.80-0.85 and other 0.42-0.45 (symmetric: 0.82-0.88, 0.12-0.15).
    assert float(r["sigma/other"]) < min(0.6, float(r["sigma/policy"]) - 0.2)
    assert float(r["sigma/policy/ci_low"]) < float(r["sigma/policy"]) < float(
        r["sigma/policy/ci_high"])
    assert float(r["symmetric/policy"]) > 0.7
    assert float(r["symmetric/other"]) < 0.5 * float(r["symmetric/policy"])
    assert float(r["p_value/other"]) == pytest.approx(p_value_by_hand(styles, "other"))
    for form in ("sigma", "symmetric", "effect", "heldout_sigma"):  # each with its interval
        for name in ("policy", "other"):
            assert float(r[f"{form}/{name}/ci_low"]) <= float(r[f"{form}/{name}"]) <= float(
                r[f"{form}/{name}/ci_high"]), (form, name)
    # fresh runs of the source's process: the test does not reject, and its held-out
    # effect's interval holds 1; the other style differs, most in its level and speed
    assert r["verdict/policy"].startswith("indistinguishable from the source at alpha 0.05")
    assert float(r["effect/policy/ci_low"]) < 1 < float(r["effect/policy/ci_high"])
    assert r["verdict/other"].startswith("differs from the source (p = ")
    assert float(r["p_value/other"]) <= 0.05 < float(r["p_value/policy"])
    assert {f"power/{c}" for c in ("none", "tempo_slow", "offset")} <= set(r.index)
    # own data: a value column, and no paper to compare with
    table = pd.read_csv(run / "results.csv", keep_default_na=False)
    assert list(table.columns) == ["quantity", "paper", "value", "note"]
    assert (table["paper"] == "").all()
    assert "| quantity | paper | value | note |" in (run / "report.md").read_text()
    scores = pd.read_csv(run / "scores.csv")
    assert sorted(scores.groupby("set").size().items()) == [("other", 8), ("policy", 8),
                                                            ("source", 10)]
    assert (run / "figures" / "sigma_heatmap.png").stat().st_size > 0
    counts = read_row_counts(run / "recording.rrd")
    assert counts["/data/policy/fresh_001/steer"] == 1200  # 24 s at 50 Hz
    n_windows = scores.query("trajectory == 'fresh_001'")["symbols"].item()
    assert counts["/hmm/window_loglik/policy/fresh_001"] == n_windows


def fake_result(p_value: float, stream_p: dict) -> "TwoSampleResult":
    from hmmskill.two_sample import TwoSampleResult

    streams = pd.DataFrame({"p_value": list(stream_p.values())},
                           index=pd.Index(list(stream_p), name="stream"))
    return TwoSampleResult(p_value, (1, 1, 1), (1, 1, 1), (0.9, 1.1), streams, 99,
                           pd.DataFrame())


@pytest.mark.parametrize("p_value, power, expected", [
    (0.01, {}, "differs from the source (p = 0.01 <= alpha 0.05); it differs most in speed"),
    (0.05, {}, "differs from the source (p = 0.05"),  # at alpha exactly: rejected
    (0.2, {"tempo_slow": ("a tempo change of 30% (slower)", 0.4),
           "offset": ("an offset", 0.95)},
     "indistinguishable from the source at alpha 0.05 (p = 0.2); on this source it would "
     "miss a tempo change of 30% (slower) (power 0.40)"),
    (0.2, {"offset": ("an offset", 0.95)}, "indistinguishable from the source at alpha "
     "0.05 (p = 0.2); on this source it sees every standard change with power >= 0.9"),
    (0.2, {}, "indistinguishable from the source at alpha 0.05 (p = 0.2)"),
])
def test_each_verdict_follows_the_stated_rule(p_value, power, expected):
    from studies.own_data.verdict import judge

    result = fake_result(p_value, {"speed": 0.01, "level/0": 0.5})
    label, sentence = judge(result, 0.05, power)
    assert sentence.startswith(expected) and label == expected.split()[0]


def test_a_set_too_small_for_the_test_says_so():
    from studies.own_data.verdict import too_few

    assert too_few(3)[1].startswith("too few recordings to judge: 3, where the test needs "
                                    "at least 4")


def test_window_seconds_is_the_window_at_the_source_rate(styles, tmp_path):
    """0.32 s at 50 Hz is the default 16 samples: the same numbers as giving 16."""
    common = ["data.source=demos/*.csv", "+data.compare.other=other"]
    seconds = results(run_inprocess(styles, "validate", *common,
                                    "data.window_seconds=0.32"))
    samples = results(run_inprocess(styles, "validate", *common, "study.encoder.window=16"))
    pd.testing.assert_series_equal(seconds, samples)
    other = results(run_inprocess(styles, "validate", *common,
                                  "data.window_seconds=0.64"))
    assert other["sigma/other"] != samples["sigma/other"]  # 32 samples: another encoder
    with pytest.raises(TrajectoryError, match=r"window_seconds=0.01 is 0 sample\(s\) at the "
                                              r"source's rate of 50"):
        run_inprocess(styles, "validate", *common, "data.window_seconds=0.01")
    with pytest.raises(ValueError, match="data.window_seconds must be given with a "
                                         "time column"):
        run_inprocess(styles, "validate", *common, "data.window_seconds=1",
                      "data.time_column=null")


def p_value_by_hand(styles: Path, name: str) -> float:
    """p_value/NAME of the README's validate command from the library's parts: the
    test of the study's settings, seeded as the study seeds it."""
    from studies.own_data.validate import content_digest

    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["study=validate", "scale=smoke"])
    study, _ = resolve(cfg)
    ctx = RunContext(styles, 0, "smoke", cache=None, recording=None)
    source, other = ([load_trajectory(p, time_column="time").data
                      for p in sorted((styles / folder).glob("*.csv"))]
                     for folder in ("demos", name))
    encoder = study.encoder.build(random_state=ctx.seed_for("encoder")).fit(source)
    pieces = [p for s in encoder.transform(other)
              for p in split_subsequences(s, study.subsequence, 1)]
    seed = ctx.seed_for(f"test/{content_digest(pieces)}")
    return study.test.run(source, other, seed, study.encoder, study.hmm).p_value


def test_rank_puts_the_sluggish_operations_at_the_bottom(tmp_path):
    rng = np.random.default_rng(3)
    folder = tmp_path / "operations"
    folder.mkdir()
    labels = []
    for i in range(24):
        slow = i % 4 == 1  # 6 sluggish among 24
        time, xyz = operation(rng, slow)
        save_trajectory(folder / f"op{i:02d}.csv", xyz, ("x", "y", "z"), time=time)
        labels.append({"trajectory": f"op{i:02d}", "quality": "bad" if slow else "fine"})
    pd.DataFrame(labels).to_csv(tmp_path / "quality.csv", index=False)
    proc = run_app("study=rank", "scale=smoke", "data.source=operations/*.csv",
                   "data.columns=[z]",
                   "data.labels=quality.csv", "data.good=[fine]", "hydra.run.dir=run",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = results(tmp_path / "run")
    assert float(r["auc/total"]) > 0.8
    ranking = pd.read_csv(tmp_path / "run" / "ranking.csv")
    assert list(ranking["rank"]) == list(range(1, 25))
    assert ranking["loglik_total"].is_monotonic_decreasing
    assert ranking.tail(3)["label"].eq("bad").all()
    assert r["ranking/worst"] in set(ranking.query("label == 'bad'").trajectory)
    entities = logged_entities(tmp_path / "run" / "recording.rrd")
    for word in ("best", "worst"):  # per iteration, as static bars (no timeline)
        assert entities[f"hmm/iteration_score/{word}"] == {"archetypes": {"BarChart"},
                                                           "timelines": set()}
    assert (tmp_path / "run" / "figures" / "ranking.png").is_file()


def test_every_file_format_gives_the_same_sigma(styles, tmp_path):
    formats = {"csv": ".csv", "npz": ".npz", "parquet": ".parquet", "npy": ".npy"}
    for name, suffix in formats.items():
        for path in sorted((styles / "other").glob("*.csv"))[:3]:
            t = load_trajectory(path, time_column="time")
            (tmp_path / name).mkdir(exist_ok=True)
            save_trajectory(tmp_path / name / f"{path.stem}{suffix}", t.data, t.columns,
                            time=t.time)
            back = load_trajectory(tmp_path / name / f"{path.stem}{suffix}",
                                   time_column="time", names=("time", *t.columns))
            assert np.array_equal(back.data, t.data) and np.array_equal(back.time, t.time)
    run = run_inprocess(tmp_path, "validate", f"data.source={styles / 'demos'}",
                        "study.n_boot=20",
                        "study.power_repeats=0", "data.names=[time,steer,pedal]",
                        *(f"+data.compare.{n}={tmp_path / n}" for n in formats))
    r = results(run)
    sigmas = [float(r[f"sigma/{n}"]) for n in formats]
    assert sigmas == pytest.approx([sigmas[0]] * 4, rel=1e-12)
    assert "symmetric/csv" not in r.index  # 3 files: too few symbols for an HMM of its own
    assert "WARNING" in pd.read_csv(run / "results.csv").set_index("quantity").loc[
        "sigma/csv", "note"]


# --- bad input ------------------------------------------------------------------------


@pytest.fixture
def bad_inputs(styles, tmp_path):
    """A copy of a few demos, one of them damaged by ``damage(name, frame)``."""
    def make(damage):
        folder = tmp_path / "bad"
        folder.mkdir()
        for path in sorted((styles / "other").glob("*.csv"))[:3]:
            frame = pd.read_csv(path)
            frame = damage(path.stem, frame)
            frame.to_csv(folder / path.name, index=False)
        return folder
    return make


def damaged(stem, change):
    return lambda name, frame: change(frame) if name == stem else frame


def set_cell(row, column, value):
    def change(frame):
        frame = frame.astype(object)
        frame.loc[row, column] = value
        return frame
    return change


BAD = {
    "non-numeric": (damaged("other_002", set_cell(41, "pedal", "oops")),
                    r"other_002.csv: the non-numeric value 'oops' at data row 42 .*"
                    r"column 'pedal'"),
    "nan": (damaged("other_003", set_cell(9, "steer", "nan")),
            r"other_003.csv: the value 'nan' .* at data row 10 .*column 'steer'"),
    "columns differ": (damaged("other_002", lambda f: f.rename(columns={"pedal": "brake"})),
                       r"other_002.csv: (has no column 'pedal'|its columns .* differ from "
                       r"those of the first file .*missing 'pedal')"),
    "short": (damaged("other_001", lambda f: f.iloc[:10]),
              r"other_001.csv: has 10 rows, shorter than one window"),
    "non-uniform time": (damaged("other_003", set_cell(100, "time", 2.01)),
                         r"other_003.csv: time column 'time' is not uniformly sampled"),
}


@pytest.mark.parametrize("where", ["source", "compare"])
@pytest.mark.parametrize("case", list(BAD))
def test_bad_file_fails_before_training_naming_it(styles, bad_inputs, case, where):
    damage, message = BAD[case]
    folder = bad_inputs(damage)
    good = styles / "demos"
    source, compare = (folder, good) if where == "source" else (good, folder)
    with pytest.raises(TrajectoryError, match=message):
        run_inprocess(folder.parent, "validate", f"data.source={source}",
                      f"+data.compare.policy={compare}",
                      f"+data.compare.other={styles / 'other'}/*.csv")
    for name in ("results.csv", "recording.rrd", "scores.csv"):
        assert not (folder.parent / "run" / name).exists()


def test_a_set_with_no_usable_window_is_an_error_and_short_files_can_be_skipped(
        styles, bad_inputs):
    folder = bad_inputs(lambda name, frame: frame.iloc[:10] if name != "other_003"
                        else frame)
    args = ["validate", f"data.source={styles / 'demos'}", "data.skip_short=true",
            "study.n_boot=20", "study.power_repeats=0"]
    run = run_inprocess(folder.parent, *args, f"+data.compare.policy={folder}")
    assert float(results(run)["symbols/policy"]) == 149  # only other_003 is kept
    (run / "results.csv").unlink()
    (folder / "other_003.csv").unlink()
    with pytest.raises(TrajectoryError, match=r"data.compare.policy: no usable window: "
                                              r"all 2 files are shorter than one window"):
        run_inprocess(folder.parent, *args, f"+data.compare.policy={folder}")
    assert not (run / "results.csv").exists()


def test_a_glob_that_matches_nothing_exits_non_zero_with_nothing_written(styles, tmp_path):
    proc = run_app("study=validate", f"data.source={styles / 'demos'}",
                   "+data.compare.policy=rollout/*.csv", f"hydra.run.dir={tmp_path / 'run'}",
                   cwd=tmp_path)
    assert proc.returncode != 0
    assert "data.compare.policy='rollout/*.csv' matched no files" in proc.stderr
    assert not (tmp_path / "run" / "results.csv").exists()
    assert not (tmp_path / "run" / "recording.rrd").exists()


def test_a_comparison_at_another_sample_rate_is_an_error(styles, tmp_path):
    t = load_trajectory(styles / "other" / "other_001.csv", time_column="time")
    (tmp_path / "slow").mkdir()
    save_trajectory(tmp_path / "slow" / "slow.csv", t.data, t.columns, time=t.time * 2)
    with pytest.raises(TrajectoryError, match=r"slow.csv: samples at 25 .* source"):
        run_inprocess(tmp_path, "validate", f"data.source={styles / 'demos'}",
                      f"+data.compare.policy={tmp_path / 'slow'}")
    assert not (tmp_path / "run" / "results.csv").exists()


@pytest.mark.parametrize("labels, message", [
    ("trajectory,grade\nop00,fine\n", r"needs the columns 'trajectory' and 'label'"),
    ("trajectory,label\nop00,fine\nop99,bad\n", r"line 3 labels 'op99', which is not"),
    ("trajectory,label\nop00,fine\nop01,fine\n", r"makes every labelled trajectory good"),
])
def test_bad_labels_fail_before_training(tmp_path, labels, message):
    rng = np.random.default_rng(0)
    (tmp_path / "ops").mkdir()
    for i in range(3):
        time, xyz = operation(rng, False)
        save_trajectory(tmp_path / "ops" / f"op{i:02d}.csv", xyz, ("x", "y", "z"), time=time)
    (tmp_path / "labels.csv").write_text(labels)
    with pytest.raises(TrajectoryError, match=message):
        run_inprocess(tmp_path, "rank", f"data.source={tmp_path / 'ops'}",
                      "data.labels=labels.csv", "data.good=[fine]")
    assert not (tmp_path / "run" / "results.csv").exists()


@pytest.mark.parametrize("override, message", [
    ("+data.compare.source=x.csv", "data.compare must be keyed by names other than"),
    ("data.source=''", "data.source must be a file, folder or glob"),
    ("data.columns=[time]", "data.columns must be without the time column"),
])
def test_bad_data_settings_name_the_key(tmp_path, override, message):
    with pytest.raises(ValueError, match=message):
        run_inprocess(tmp_path, "validate", override)


def test_rank_rejects_two_operations_with_one_name(tmp_path):
    rng = np.random.default_rng(0)
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        time, xyz = operation(rng, False)
        save_trajectory(tmp_path / folder / "op.csv", xyz, ("x", "y", "z"), time=time)
    with pytest.raises(TrajectoryError, match=r"b/op.csv: has the same name 'op' as .*a/op"):
        run_inprocess(tmp_path, "rank", f"data.source=[{tmp_path / 'a'},{tmp_path / 'b'}]")
    assert not (tmp_path / "run" / "results.csv").exists()
