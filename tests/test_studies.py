"""The Hydra app: config composition and validation, a real multirun, report, cache, toy."""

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
from hmmskill.io.recording import read_row_counts
from hmmskill.worlds import difference as toy
from studies._app.registry import all_studies, register
from studies._app.run import InputError, resolve

ROOT = Path(__file__).resolve().parents[1]
STUDY_NAMES = sorted(p.stem for p in (ROOT / "conf" / "study").glob("*.yaml"))


def run_app(*args, cwd, timeout=300):
    env = dict(os.environ, MUJOCO_GL="egl", HYDRA_FULL_ERROR="0")
    return subprocess.run([sys.executable, "-m", "studies", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def composed(*overrides):
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_every_study_yaml_has_a_module_and_the_other_way_round():
    assert sorted(all_studies()) == STUDY_NAMES
    assert "toy" in STUDY_NAMES


@pytest.mark.parametrize("scale", ["paper", "smoke"])
@pytest.mark.parametrize("name", STUDY_NAMES)
def test_every_study_composes_and_validates_at_every_scale(name, scale):
    cfg = composed(f"study={name}", f"scale={scale}")
    study, scale_cfg = resolve(cfg)
    assert study.name == name and scale_cfg.name == scale
    assert type(study) is all_studies()[name].schema


def test_scale_picks_sizes_and_an_override_beats_both():
    assert resolve(composed("study=toy", "scale=paper"))[0].n_runs == 20
    assert resolve(composed("study=toy", "scale=smoke"))[0].n_runs == 6
    assert resolve(composed("study=toy", "scale=smoke", "study.n_runs=9"))[0].n_runs == 9


@pytest.mark.parametrize(
    "override, message",
    [
        ("study.bogus=1", "Key 'bogus' not in 'ToyStudy'"),
        ("study.n_runs=abc", "Value 'abc' of type 'str' could not be converted to Integer"),
        ("study.n_runs=-3", "study.n_runs must be > 0, got -3"),
        ("study.encoder.layout=sideways", "study.encoder: layout"),
        ("scale=huge", "Could not find 'scale/huge'"),
        ("study=nope", "Available options in 'study'"),
    ],
)
def test_bad_overrides_fail_before_work_with_a_clear_message(tmp_path, override, message):
    """Composed and run as the app does, in this process; the command line's one line
    and status are ``test_a_users_mistake_is_one_line_without_a_traceback``'s."""
    study, extra = (override.split("=", 1)[1], []) if override.startswith("study=") \
        else ("toy", [override])
    with pytest.raises(Exception) as raised:
        run_inprocess(tmp_path, study, *extra)
    assert message in error_chain(raised.value)
    assert not (tmp_path / "run").exists()  # no folder of a run that never started


def test_a_cache_dir_that_is_a_file_fails_before_work_leaving_no_folder(tmp_path):
    (tmp_path / "plain").write_text("x")
    proc = run_app("study=toy", "scale=smoke", f"cache_dir={tmp_path / 'plain' / 'cache'}",
                   cwd=tmp_path)
    assert proc.returncode != 0
    assert f"error: cache_dir={tmp_path / 'plain' / 'cache'}: {tmp_path / 'plain'} is a " \
           "file, not a folder" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "outputs" / "runs").exists()


@pytest.mark.parametrize("study, override, message", [
    ("sensitivity", "study.n_states_grid=[3,3]",
     "study.n_states_grid must be a list of distinct ints >= 2 (3 given twice)"),
    ("sensitivity", "study.training_fraction_grid=[0.5,nan]",
     "study.training_fraction_grid must be a list of fractions in (0, 1] (not nan)"),
    ("sm2_cartesian", "study.budget.levels=[4,4,8]",
     "study.budget.levels must be a list of distinct codebook sizes >= 2 (4 given twice)"),
    ("sm2_cartesian", "study.monitor.compare=[increment,increment]",
     "study.monitor.compare must be a list of distinct detectors ('increment' given twice)"),
    ("sm2_cartesian", "study.monitor.curve_budgets=[0.5,nan]",
     "study.monitor.curve_budgets must be a list of alarms per minute > 0 (not nan)"),
    ("model_selection", "study.hidden_units_grid=[4,2,4]",
     "study.hidden_units_grid must be a list of distinct sizes >= 1 (4 given twice)"),
    ("model_selection", "study.prev_states_grid=[]",
     "study.prev_states_grid must be a non-empty list of sizes >= 0"),
    ("measures", "study.graded_drivers=[stan,stan]", "('stan' given twice)"),
    ("sm2_cartesian", "study.budget.levels=[2,100000]",
     "study.budget.levels must be codebook sizes below 1 / study.hmm.floor = 10000"),
    ("model_selection", "study.encoder.window=100000",
     "study.encoder.window must be <= the 3000 steps of study.drive_minutes = 1 min"),
    ("measures", "study.toy.run_steps=10",
     "study.toy.run_steps must be >= study.toy.encoder.window = 16 (one window a run)"),
    ("measures", "study.heldout_pieces=100000", "study.heldout_pieces must be at most 93 "),
    ("validate", "data.outlier_ratio=0",
     "data.outlier_ratio must be > 0, or null (no check), got 0"),
    ("sensitivity", "study.n_levels_grid=[16,100000]",
     "study.n_levels_grid must be codebook sizes below 1 / study.hmm.floor"),
])
def test_lists_of_settings_are_distinct_and_finite_before_work(study, override, message):
    with pytest.raises(InputError, match=re.escape(message)):
        resolve(composed(f"study={study}", "scale=smoke", override))


def test_a_run_folder_that_cannot_be_made_is_one_error_line(tmp_path):
    (tmp_path / "plain").write_text("x")
    proc = run_app("study=toy", "scale=smoke", f"hydra.run.dir={tmp_path / 'plain' / 'run'}",
                   cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip() == (f"error: cannot make or write the run folder "
                                   f"{tmp_path / 'plain' / 'run'}: Not a directory")


def test_a_failed_rerun_into_a_used_folder_leaves_no_earlier_results(tmp_path):
    run = tmp_path / "run"
    first = run_app("study=toy", "scale=smoke", f"hydra.run.dir={run}", cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    (run / "notes.txt").write_text("mine")
    assert (run / "results.csv").is_file() and (run / "figures").is_dir()
    again = run_app("study=toy", "scale=smoke", "study.n_runs=-3", f"hydra.run.dir={run}",
                    cwd=tmp_path)
    assert again.returncode != 0 and "study.n_runs must be > 0" in again.stderr
    left = sorted(p.name for p in run.iterdir())
    assert left == [".hydra", "notes.txt", "study.log"]  # a user's own file stays
    assert "held an earlier run's outputs: removed" in (run / "study.log").read_text()


def test_toy_rms_against_hand_computed_values():
    table = toy.table1(corrected=True)
    # Model errors are 0.01 * (y(k) - y(k-1)) or sums like it, row by row, by hand:
    # model2: 0.01 y(k) - 0.01 y(k-1) -> [0, 0, -0.005, 0.001, 0.002, -0.002]
    # model1: 0.01 y(k) + 0.01 y(k-1) -> [0.002, 0.002, -0.001, 0.005, 0.002, 0.002]
    # model3: -0.01 y(k) - 0.01 y(k-1) -> the negative of model1's
    hand = {
        "model1": np.sqrt((4 + 4 + 1 + 25 + 4 + 4) * 1e-6 / 6),
        "model2": np.sqrt((0 + 0 + 25 + 1 + 4 + 4) * 1e-6 / 6),
        "model3": np.sqrt((4 + 4 + 1 + 25 + 4 + 4) * 1e-6 / 6),
    }
    for name, expected in hand.items():
        assert toy.rms_error(toy.COEFFICIENTS[name], table) == pytest.approx(expected,
                                                                            rel=1e-12)
    assert toy.rms_error(toy.COEFFICIENTS["system"], table) == pytest.approx(0, abs=1e-15)
    assert toy.rms_error(toy.COEFFICIENTS["system"], toy.table1(corrected=False)) > 0.05


def test_figure1_model1_diverges_and_model2_tracks():
    x = toy.sine_input(300)
    y = {name: toy.simulate(c, x) for name, c in toy.COEFFICIENTS.items()}
    assert np.abs(y["model1"][-50:]).max() > 5 * np.abs(y["system"][-50:]).max()
    assert np.abs(y["model2"] - y["system"]).max() < 0.1 * np.abs(y["system"]).max()


def test_cache_entry_is_complete_or_absent(tmp_path):
    cache = ArrayCache(tmp_path)
    key = {"what": "drive", "seed": 1}

    def interrupted():
        raise KeyboardInterrupt("stopped midway")

    with pytest.raises(KeyboardInterrupt):
        cache.get_or_make("drives", key, interrupted)
    assert not cache.entry("drives", key).exists()
    # A half-built folder left by a killed process is not an entry either.
    (tmp_path / "drives" / f".{cache.entry('drives', key).name}.x.part").mkdir(parents=True)
    calls = []

    def make():
        calls.append(1)
        return {"y": np.arange(3.0)}

    first = cache.get_or_make("drives", key, make)
    second = cache.get_or_make("drives", key, make)
    assert len(calls) == 1
    np.testing.assert_array_equal(first["y"], second["y"])
    assert cache.get_or_make("drives", {**key, "seed": 2}, make) and len(calls) == 2


@pytest.fixture(scope="module")
def smoke_sweep(tmp_path_factory):
    """One real multirun over two studies, in parallel through the joblib launcher."""
    tmp = tmp_path_factory.mktemp("sweep")
    proc = run_app("--multirun", "study=toy,benchmark", "scale=smoke",
                   "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                   f"hydra.sweep.dir={tmp / 'multirun'}", f"cache_dir={tmp / 'cache'}",
                   cwd=tmp, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return tmp / "multirun"


@pytest.mark.parametrize("study", ["toy", "benchmark"])
def test_multirun_writes_results_figures_recording(smoke_sweep, study):
    run_dir = smoke_sweep / f"{['toy', 'benchmark'].index(study)}_{study}_scale=smoke"
    results = pd.read_csv(run_dir / "results.csv", keep_default_na=False)
    assert list(results.columns[:4]) == ["quantity", "paper", "reproduced", "note"]
    assert len(results) >= 3
    figures = list((run_dir / "figures").glob("*.png"))
    assert figures and all(f.stat().st_size > 5000 for f in figures)
    counts = read_row_counts(run_dir / "recording.rrd")
    assert any(path.startswith(("/signals", "/hmm", "/benchmark")) for path in counts)
    assert (run_dir / ".hydra" / "config.yaml").is_file()
    assert (run_dir / "study.log").read_text().count("INFO") >= 2
    if study == "toy":
        assert {"/signals/fig1/system", "/hmm/training/loglik"} <= set(counts)
        assert counts["/signals/fig1/system"] == 300
        assert (run_dir / "figures" / "fig1_trajectories.png").is_file()
        rows = results.set_index("quantity")
        assert float(rows.loc["table1/row1/x", "reproduced"]) == 0.25
        assert float(rows.loc["rms/model2", "reproduced"]) == pytest.approx(0.0023805, 1e-4)


def test_multirun_report_links_every_study(smoke_sweep):
    report = (smoke_sweep / "report.md").read_text()
    assert "## toy (smoke)" in report and "## benchmark (smoke)" in report
    assert "| rms/model2 | the same for all three |" in report
    for link in [line.split("](")[1].rstrip(")") for line in report.splitlines()
                 if line.startswith("![")]:
        assert (smoke_sweep / link).is_file()


def test_parallel_and_serial_runs_agree(smoke_sweep, tmp_path):
    proc = run_app("study=toy", "scale=smoke", f"hydra.run.dir={tmp_path / 'serial'}",
                   f"cache_dir={tmp_path / 'cache'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    parallel_dir = smoke_sweep / "0_toy_scale=smoke"
    serial = pd.read_csv(tmp_path / "serial" / "results.csv")
    parallel = pd.read_csv(parallel_dir / "results.csv")
    pd.testing.assert_frame_equal(serial, parallel)


def test_submitit_local_launcher_runs_the_slurm_code_path(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    proc = run_app("--multirun", "study=toy", "scale=smoke", "hydra/launcher=submitit_local",
                   "hydra.launcher.timeout_min=10", f"cache_dir={tmp_path / 'cache'}",
                   cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # the default sweep folder (unique suffix) is resolved once, also in submitit's jobs
    [sweep] = (tmp_path / "outputs" / "multirun").iterdir()
    run_dir = sweep / "0_toy_scale=smoke"
    assert (run_dir / "results.csv").is_file() and (run_dir / "recording.rrd").is_file()
    assert (sweep / "report.md").is_file()


def test_slurm_launcher_config_composes_to_submitit():
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["hydra/launcher=slurm"],
                      return_hydra_config=True)
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")
    assert cfg.hydra.launcher.cpus_per_task == 2
    assert cfg.hydra.job.chdir is False


@pytest.mark.parametrize("arg", ["study.data.source=x", "+study.data.compare.p=f",
                                 "~study.data.compare.p"])
def test_the_old_form_of_a_data_key_is_refused_with_its_new_name(arg, capsys):
    from studies.__main__ import check_old_data_keys

    check_old_data_keys(["study=validate", "data.source=x", "study.encoder.window=8"])
    with pytest.raises(SystemExit) as stopped:
        check_old_data_keys(["study=validate", arg])
    assert stopped.value.code == 1
    assert f"write {arg.replace('study.data.', 'data.')!r}" in capsys.readouterr().err


def test_the_data_block_is_a_top_level_key_the_study_reads_as_its_data():
    """``data.*`` is a real key: ``--cfg job`` shows it, a typo is Hydra's error at
    composition, a bad value the schema's check, and the study gets it as ``study.data``."""
    cfg = composed("study=validate", "scale=smoke", "data.source=demos/*.csv",
                   "+data.compare.policy=r/*.csv")
    assert "data" not in cfg.study and cfg.data.source == "demos/*.csv"
    study, _ = resolve(cfg)
    assert study.data.source == "demos/*.csv" and study.data.compare == {"policy": "r/*.csv"}
    assert study.data.time_column == "time"  # conf/study/validate.yaml's value
    with pytest.raises(Exception, match="sourc"):
        composed("study=validate", "data.sourc=x")
    with pytest.raises(InputError, match="data.rate_tolerance must be >= 0"):
        resolve(composed("study=validate", "data.rate_tolerance=-1"))
    with pytest.raises(InputError, match="data must be left out: study toy reads no files"):
        resolve(composed("study=toy", "data=x"))


@pytest.mark.parametrize("line, offered, not_offered", [
    ("study=validate data.", ["data.source=", "data.columns.", "data.compare."],
     ["study.data.source="]),
    ("study=validate data.so", ["data.source="], []),
    ("study=validate data.source=x data.co", ["data.columns.", "data.compare."], []),
    ("study=rank data.", ["data.labels=", "data.good."], ["data.compare."]),
    ("study=validate study.", ["study.encoder.", "study.hmm."], ["study.data."]),
])
def test_tab_completion_offers_the_data_keys(tmp_path, line, offered, not_offered):
    """Hydra's bash completion (what ``eval "$(hmmskill -sc install=bash)"`` installs
    calls) offers the own-data study's ``data.`` keys, as it offers any key."""
    env = dict(os.environ, COMP_LINE=f"hmmskill {line}", COMP_POINT=str(len(line) + 9))
    proc = subprocess.run([sys.executable, "-m", "studies", "-sc", "query=bash"], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    words = proc.stdout.split()
    assert set(offered) <= set(words), words
    assert not set(not_offered) & set(words), words


def test_a_users_mistake_is_one_line_without_a_traceback(tmp_path):
    proc = run_app("study=toy", "scale=smoke", "study.n_runs=-3",
                   f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path)
    assert proc.returncode == 1
    assert "error: study.n_runs must be > 0, got -3" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_toy_sigmas_match_the_library_by_hand(smoke_sweep):
    """The toy study's sigma and symmetric sigma of model2, recomputed from the world,
    the encoder, the HMM and Eq. 7 directly, and the orderings the paper argues for."""
    from hmmskill.similarity import (
        split_subsequences,
        stochastic_similarity,
        symmetric_similarity,
    )
    from studies._app.run import RunContext

    study, _ = resolve(composed("study=toy", "scale=smoke"))
    ctx = RunContext(smoke_sweep, 0, "smoke", cache=None, recording=None)
    shape = (study.n_runs, study.run_steps)
    outputs = {name: toy.simulate(toy.COEFFICIENTS[name], toy.random_input(
        shape, study.input_std, study.input_correlation, ctx.rng(f"input/{name}")))
        for name in ("system", "model2")}
    encoder = study.encoder.build(random_state=ctx.seed_for("encoder"))
    encoder.fit([y[:, None] for y in outputs["system"]])
    pieces = {name: [p for y in runs
                     for p in split_subsequences(encoder.encode(y[:, None]),
                                                 study.subsequence)]
              for name, runs in outputs.items()}
    hmm = study.hmm.fit(study.hmm.build(encoder.n_symbols_, ctx.seed_for("hmm")),
                        pieces["system"])
    own = study.hmm.fit(study.hmm.build(encoder.n_symbols_, ctx.seed_for("hmm")),
                        pieces["model2"])
    rows = pd.read_csv(smoke_sweep / "0_toy_scale=smoke" / "results.csv").set_index(
        "quantity")["reproduced"].astype(float)
    assert rows["sigma/model2"] == pytest.approx(
        stochastic_similarity(hmm, pieces["system"], pieces["model2"]), rel=1e-9)
    assert rows["symmetric/model2"] == pytest.approx(
        symmetric_similarity(hmm, own, pieces["system"], pieces["model2"]), rel=1e-9)
    # model1 diverges: far below the others, one-sided and symmetric
    assert rows["sigma/model1"] < 0.5 * min(rows["sigma/model2"], rows["sigma/system_fresh"])
    assert rows["symmetric/model1"] < 0.5 * rows["symmetric/model2"]
    assert rows["symmetric/order_model2>model3>model1"] == 1.0
