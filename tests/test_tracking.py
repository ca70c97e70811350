"""Tracking runs: the summary across a sweep's seeds, reports, and folders that never collide."""

import math
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from scipy import stats

from studies._app import runfolder
from studies._app.registry import register
from studies._app.report import write_report
from studies._app.summary import COLUMNS
from studies.sm2.goals import GOALS

ROOT = Path(__file__).resolve().parents[1]


def run_app(*args, cwd, timeout=300):
    env = dict(os.environ, MUJOCO_GL="egl", HYDRA_FULL_ERROR="0")
    return subprocess.run([sys.executable, "-m", "studies", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def start_app(*args, cwd):
    env = dict(os.environ, MUJOCO_GL="egl", HYDRA_FULL_ERROR="0")
    return subprocess.Popen([sys.executable, "-m", "studies", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def file_mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# ------------------------------------------------------------------ a real sweep
@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """The issue's sweep, in the default (unique) sweep folder, through joblib's workers."""
    tmp = tmp_path_factory.mktemp("tracking")
    proc = run_app("--multirun", "study=toy,sm2_cartesian", "scale=smoke", "seed=0,1,2",
                   "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                   f"cache_dir={tmp / 'cache'}", cwd=tmp, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    folders = list((tmp / "outputs" / "multirun").iterdir())
    assert len(folders) == 1, folders  # every worker resolved the same sweep folder
    return folders[0]


def test_job_folders_name_what_they_hold(sweep):
    jobs = {d.name for d in sweep.iterdir() if d.is_dir()}
    expected = {f"{i}_toy_scale=smoke,seed={i}" for i in range(3)} | {
        f"{i + 3}_sm2_cartesian_scale=smoke,seed={i}" for i in range(3)}
    assert jobs == expected
    for name in expected:
        cfg = OmegaConf.load(sweep / name / ".hydra" / "config.yaml")
        assert name.endswith(f"seed={cfg.seed}") and f"_{cfg.study.name}_" in name
    assert not (sweep / runfolder.LOCK_NAME).exists()  # released at the sweep's end


def test_summary_has_a_row_per_group_and_quantity(sweep):
    summary = pd.read_csv(sweep / "summary.csv", dtype={"paper": str, "holds": str},
                          keep_default_na=False)
    assert list(summary.columns) == list(COLUMNS)
    assert summary.groupby("study")["group"].unique().map(list).to_dict() == {
        "toy": ["study=toy scale=smoke"],
        "sm2_cartesian": ["study=sm2_cartesian scale=smoke"]}
    # n: the runs where the quantity is a finite number (a detection delay with nothing
    # detected is NaN in that run's results.csv, and is left out, not counted as 0)
    finite = pd.concat([pd.read_csv(d / "results.csv").assign(study=d.name.split("_", 1)[1]
                                                               .rsplit("_scale", 1)[0])
                        for d in sweep.iterdir() if (d / "results.csv").is_file()])
    finite = finite[np.isfinite(pd.to_numeric(finite["reproduced"], errors="coerce"))
                    & ~finite["quantity"].isin(["best", "worst"])]
    expected_n = finite.groupby(["study", "quantity"]).size()
    got_n = summary.set_index(["study", "quantity"])["n"]
    assert got_n.sort_index().to_dict() == expected_n.sort_index().to_dict()
    assert (got_n == 3).mean() > 0.9  # nearly every quantity is a number in every run
    assert not summary.duplicated(["group", "quantity"]).any()
    rows = summary.set_index(["study", "quantity"])
    # 0/1 rows say in how many runs they hold; no other row does
    binary = summary["quantity"].str.contains("/order_") | summary["quantity"].str.startswith(
        "finding/")
    # the toy's two, and sm2_cartesian's paper-001 goals (studies.sm2.goals)
    assert binary.sum() == 2 + len(GOALS)
    assert {f"finding/{g}" for g in GOALS} <= set(summary.loc[binary, "quantity"])
    assert summary.loc[binary, "holds"].str.fullmatch(r"[0-3]/3").all()
    assert (summary.loc[~binary, "holds"] == "").all()
    # the paper's value once, not once per run
    assert rows.loc[("toy", "table1/row1/x"), "paper"] == "0.4"
    assert rows.loc[("sm2_cartesian", "data/n_operations"), "paper"] == "100"
    # the best and worst operation's numbers are names, not measures: no median of them
    cartesian = pd.read_csv(sweep / "3_sm2_cartesian_scale=smoke,seed=0" / "results.csv")
    assert {"best", "worst"} <= set(cartesian["quantity"])
    assert not {"best", "worst"} & set(summary["quantity"])
    # non-numeric results (none here) and numbers agree with the runs' own results.csv
    runs = [pd.read_csv(sweep / f"{i}_toy_scale=smoke,seed={i}" / "results.csv",
                        index_col="quantity") for i in range(3)]
    for quantity in ("sigma/model2", "symmetric/order_model2>model3>model1",
                     "symbols/system"):
        x = np.array([float(r.loc[quantity, "reproduced"]) for r in runs])
        row = rows.loc[("toy", quantity)]
        assert row["mean"] == pytest.approx(x.mean())
        assert row["median"] == pytest.approx(np.median(x))
        assert (row["min"], row["max"]) == pytest.approx((x.min(), x.max()))
        assert float(row["std"]) == pytest.approx(x.std(ddof=1), abs=1e-12)
    held = int(sum(float(r.loc["symmetric/order_model2>model3>model1", "reproduced"]) == 1
                   for r in runs))
    assert rows.loc[("toy", "symmetric/order_model2>model3>model1"), "holds"] == f"{held}/3"


def test_sigma_rows_get_a_t_interval_of_the_mean(sweep):
    summary = pd.read_csv(sweep / "summary.csv", keep_default_na=False,
                          dtype={"paper": str, "holds": str})
    sigma = (summary["quantity"].str.match(r"(sigma|symmetric)/") & (summary["holds"] == "")
             & ~summary["quantity"].str.endswith(("/ci_low", "/ci_high")))
    assert sigma.sum() == 8  # a run's own interval bounds get no interval of their mean
    low = pd.to_numeric(summary["t95_low"])
    high = pd.to_numeric(summary["t95_high"])
    assert ((low[sigma] <= summary["mean"][sigma]) & (summary["mean"][sigma] <= high[sigma])).all()
    assert low[~sigma].isna().all() and high[~sigma].isna().all()
    row = summary[summary["quantity"] == "sigma/model2"].iloc[0]
    half = stats.t.ppf(0.975, 2) * float(row["std"]) / math.sqrt(3)
    assert float(row["t95_high"]) - float(row["mean"]) == pytest.approx(half)


def test_report_starts_with_the_summary_and_names_every_section(sweep):
    report = (sweep / "report.md").read_text()
    headings = [line for line in report.splitlines() if line.startswith("## ")]
    assert headings[0] == "## Summary across runs" and headings[1] == "## Runs"
    sections = headings[2:]
    assert len(sections) == 6 and len(set(sections)) == 6  # no two alike
    assert "## toy (smoke): study=toy scale=smoke seed=2" in sections[2]
    summary_part = report.split("## Runs")[0]
    assert "| symmetric/order_model2>model3>model1 | expected (section 2.1) |" in summary_part
    assert "Student-t" in summary_part
    assert "#### `study=sm2_cartesian scale=smoke`: 3 seeds (0, 1, 2)" in summary_part
    for study in ("toy", "sm2_cartesian"):
        figure = sweep / f"summary_{study}.png"
        assert figure.stat().st_size > 20_000
        assert f"![summary_{study}](summary_{study}.png)" in summary_part
    # written atomically, yet readable like any file this process makes
    assert file_mode(sweep / "report.md") == 0o666 & ~umask()


# ------------------------------------------------------------------ summary by hand
def fake_run(folder: Path, study: str, seed: int, overrides: list[str], rows):
    (folder / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"study": {"name": study}, "scale": {"name": "smoke"},
                                     "seed": seed}), folder / ".hydra" / "config.yaml")
    OmegaConf.save(OmegaConf.create(overrides), folder / ".hydra" / "overrides.yaml")
    if rows is not None:
        pd.DataFrame(rows, columns=["quantity", "paper", "reproduced", "note"]).to_csv(
            folder / "results.csv", index=False)


def test_swept_key_groups_and_plots_and_skips_what_is_not_a_number(tmp_path):
    num = 0
    for levels in (8, 16):
        for seed in (0, 1, 2):
            sigma = levels / 100 + seed / 10
            fake_run(tmp_path / f"{num}_validate", "validate", seed,
                     ["study=validate", f"study.encoder.n_levels={levels}", f"seed={seed}",
                      "cache_dir=/x"],
                     [("sigma/policy", "", sigma, ""), ("ranking/best", "", f"op_{seed}", ""),
                      ("finding/x", 1, int(seed != 1), ""), ("hmm/free_parameters", "", 7, "")])
            num += 1
    fake_run(tmp_path / f"{num}_validate", "validate", 3,
             ["study=validate", "study.encoder.n_levels=8", "seed=3"], None)  # crashed
    report = write_report(tmp_path).read_text()
    summary = pd.read_csv(tmp_path / "summary.csv", keep_default_na=False,
                          dtype={"holds": str})
    assert list(summary["group"].unique()) == ["study=validate study.encoder.n_levels=8",
                                               "study=validate study.encoder.n_levels=16"]
    assert "ranking/best" not in set(summary["quantity"])
    row = summary[(summary["quantity"] == "sigma/policy")
                  & summary["group"].str.endswith("=16")].iloc[0]
    assert row["n"] == 3 and row["mean"] == pytest.approx(0.26)
    assert row["std"] == pytest.approx(0.1) and row["median"] == pytest.approx(0.26)
    assert float(row["t95_low"]) == pytest.approx(0.26 - stats.t.ppf(0.975, 2) * 0.1 / math.sqrt(3))
    assert set(summary.loc[summary["quantity"] == "finding/x", "holds"]) == {"2/3"}
    figure = tmp_path / "sweep_validate_study.encoder.n_levels.png"
    assert figure.stat().st_size > 10_000
    assert "sweep_validate_study.encoder.n_levels.png" in report
    assert "**Incomplete runs, left out:** `6_validate`" in report


# ------------------------------------------------------------------ folders
def test_run_and_sweep_folders_end_in_a_unique_suffix():
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        first = compose(config_name="config", overrides=["study=toy"],
                        return_hydra_config=True)
        second = compose(config_name="config", overrides=["study=toy"],
                         return_hydra_config=True)
    assert OmegaConf.to_container(first.hydra.sweep, resolve=False)["dir"].endswith(
        "_${unique:}")
    # resolved once per config (so every job of a sweep agrees), differently per run
    assert first.hydra.run.dir == first.hydra.run.dir
    assert first.hydra.run.dir != second.hydra.run.dir
    assert first.hydra.sweep.dir != second.hydra.sweep.dir
    subdir = OmegaConf.to_container(first.hydra.sweep, resolve=False)["subdir"]
    assert "${job_folder:${hydra.job.num},${study.name},${hydra.overrides.task}}" == subdir


def test_job_folder_names_are_safe_and_bounded():
    name = runfolder.safe_name(3, "validate", "data.source=runs/*.csv,seed=1")
    assert name == "3_validate_data.source=runs--.csv,seed=1"
    long_a = runfolder.safe_name(0, "rank", "x=" + "a" * 300)
    long_b = runfolder.safe_name(0, "rank", "x=" + "a" * 299 + "b")
    assert len(long_a) == runfolder.MAX_NAME and long_a != long_b
    assert runfolder.safe_name(0, "toy", "") == "0_toy"


def test_job_folders_keep_the_swept_keys_readable():
    """A validate sweep over the window with long data globs: the two jobs' folders name
    the window they ran, the keys short and in order, the paths by their last part, and
    stay apart by the hash even where the short forms agree."""
    fixed = ["++data.compare.imitation=/home/me/recordings/imitation/*.csv",
             "data.source=/home/me/recordings/source/*.csv", "scale=smoke",
             "study=validate", "cache_dir=/tmp/c"]
    a = runfolder.job_folder(0, "validate", [*fixed, "study.window=16"])
    b = runfolder.job_folder(1, "validate", [*fixed, "study.window=64"])
    assert a.startswith("0_validate_data.compare.imitation=-.csv,data.source=-.csv,"
                        "scale=smoke,window=16~")
    assert b.startswith("1_validate_data.compare.imitation=-.csv,data.source=-.csv,"
                        "scale=smoke,window=64~")
    assert "cache_dir" not in a and "study=" not in a and len(a) <= runfolder.MAX_NAME
    other = [o.replace("/home/me", "/data") for o in fixed]
    assert runfolder.job_folder(0, "validate", [*other, "study.window=16"]) != a
    # nothing shortened: no hash, the folder is the overrides as given
    assert runfolder.job_folder(2, "toy", ["seed=2", "scale=smoke"]) == "2_toy_scale=smoke,seed=2"
    assert runfolder.job_folder(0, "toy", []) == "0_toy"
    assert runfolder.short_override("~data.compare.policy") == ("data.compare.policy", "")


def test_two_runs_started_at_once_keep_to_their_own_folders(sweep, tmp_path):
    cache = f"cache_dir={tmp_path / 'cache'}"
    a = start_app("study=toy", "scale=smoke", "seed=0", cache, cwd=tmp_path)
    b = start_app("study=toy", "scale=smoke", "seed=1", "study.n_runs=5", cache,
                  cwd=tmp_path)
    for proc in (a, b):
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-3000:]
    folders = sorted((tmp_path / "outputs" / "runs").iterdir())
    assert len(folders) == 2
    expected = {".hydra", "figures", "recording.rrd", "report.md", "results.csv",
                "study.log", runfolder.RECORD_NAME}
    by_seed = {}
    for folder in folders:
        assert {p.name for p in folder.iterdir()} == expected  # no lock, no .part left
        cfg = OmegaConf.load(folder / ".hydra" / "config.yaml")
        overrides = list(OmegaConf.load(folder / ".hydra" / "overrides.yaml"))
        assert f"seed={cfg.seed}" in overrides
        log = (folder / "study.log").read_text()
        assert log.count("study toy at scale smoke") == 1
        assert f"seed {cfg.seed} -> {folder.resolve()}" in log
        results = pd.read_csv(folder / "results.csv", index_col="quantity")
        assert results.loc["symbols/system", "note"].startswith(f"{cfg.study.n_runs} runs x")
        report = (folder / "report.md").read_text()
        assert f"## toy (smoke): {' '.join(overrides)}" in report
        by_seed[cfg.seed] = folder
    assert OmegaConf.load(by_seed[1] / ".hydra" / "config.yaml").study.n_runs == 5
    # and the seed-0 run computed exactly what the sweep's seed-0 toy job did
    pd.testing.assert_frame_equal(pd.read_csv(by_seed[0] / "results.csv"),
                                  pd.read_csv(sweep / "0_toy_scale=smoke,seed=0" /
                                              "results.csv"))


def test_a_run_refuses_a_folder_that_a_live_run_owns(tmp_path):
    owned = tmp_path / "owned"
    runfolder.claim(owned)
    try:
        for args in ([f"hydra.run.dir={owned}"], ["--multirun", f"hydra.sweep.dir={owned}"]):
            proc = run_app(*args, "study=toy", "scale=smoke", cwd=tmp_path)
            assert proc.returncode == 1
            lines = proc.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: folder ")
            assert f"in use by another live run (pid {os.getpid()}" in lines[0]
            assert {p.name for p in owned.iterdir()} == {runfolder.LOCK_NAME}
    finally:
        runfolder.release(owned)
    assert not (owned / runfolder.LOCK_NAME).exists()


def test_a_lock_is_free_once_its_owner_has_died(tmp_path):
    folder = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from studies._app import runfolder; "
        f"runfolder.claim({str(folder)!r}); print('held', flush=True); time.sleep(60)")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(runfolder.FolderInUse, match=f"pid {holder.pid} on "):
            runfolder.claim(folder)
    finally:
        holder.kill()
        holder.wait()
    # killed: its lock file is still there, but no live process holds it
    assert (folder / runfolder.LOCK_NAME).exists()
    runfolder.claim(folder)
    assert f"pid {os.getpid()} " in (folder / runfolder.LOCK_NAME).read_text()
    runfolder.release(folder)


def test_a_negative_seed_is_one_error_line(tmp_path):
    proc = run_app("study=toy", "scale=smoke", "seed=-1", f"hydra.run.dir={tmp_path / 'run'}",
                   cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip() == "error: seed must be >= 0, got -1"
    assert not (tmp_path / "run" / "results.csv").exists()


def test_a_failed_job_leaves_the_other_jobs_and_the_report(tmp_path):
    """A sweep whose first job fails still runs the rest and writes its report, which marks
    the failed job incomplete; the sweep's exit status says it failed."""
    sweep_dir = tmp_path / "sweep"
    proc = run_app("--multirun", "study=validate,toy", "scale=smoke",  # validate: no data
                   f"hydra.sweep.dir={sweep_dir}", f"cache_dir={tmp_path / 'cache'}",
                   cwd=tmp_path)
    assert proc.returncode == 1
    assert "matched no files" in proc.stderr
    assert "error: 1 job(s) of the sweep failed (0_validate_scale=smoke)" in proc.stderr
    assert not (sweep_dir / "0_validate_scale=smoke" / "results.csv").exists()
    assert (sweep_dir / "1_toy_scale=smoke" / "results.csv").is_file()
    report = (sweep_dir / "report.md").read_text()
    status = {line.split("|")[1].strip(" `"): line.split("|")[-2].strip()
              for line in report.splitlines() if line.startswith("| `")}
    assert status == {"0_validate_scale=smoke": "**incomplete**",
                      "1_toy_scale=smoke": "complete"}
    log = (sweep_dir / "0_validate_scale=smoke" / "study.log").read_text()
    assert "job failed: data.source=" in log


# ------------------------------------------------------------------ file modes
def test_every_file_a_run_writes_follows_the_umask(tmp_path):
    """Results, figures, report, recording, tables and cache entries get the mode a
    plain open() gives under the user's umask (0o002: group-writable, as on a shared
    cluster), not mkstemp's 0600."""
    from hmmskill.examples import write_examples

    write_examples(tmp_path / "ex", n_demos=4, n_rollouts=3, n_other=2, seconds=20,
                   n_operations=4, n_sluggish=1)
    env = dict(os.environ, MUJOCO_GL="egl", HYDRA_FULL_ERROR="0")
    script = (
        "import numpy as np, sys\n"
        "from hmmskill.io.cache import ArrayCache\n"
        "from hmmskill.io.trajectories import save_trajectory\n"
        "ArrayCache('cache').get_or_make('k', {'a': 1}, lambda: {'x': np.ones(3)},"
        " code=('hmmskill.io.cache',))\n"
        "save_trajectory('saved.csv', np.ones((3, 1)), ('x',))\n")
    runs = [
        [sys.executable, "-c", script],
        [sys.executable, "-m", "studies", "study=validate", "scale=smoke",
         f"data.source={tmp_path / 'ex' / 'demos'}",
         f"+data.compare.policy={tmp_path / 'ex' / 'rollouts'}", "study.n_boot=20",
         "hydra.run.dir=run"],
    ]
    for args in runs:
        proc = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=300, umask=0o002)
        assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "run"
    files = [run / n for n in ("results.csv", "report.md", "recording.rrd", "scores.csv",
                               "figures/sigma_heatmap.png", ".hydra/config.yaml")]
    files += [tmp_path / "saved.csv", *(tmp_path / "cache").rglob("*.*")]
    assert len(files) >= 9
    for path in files:
        assert file_mode(path) == 0o664, path
    for folder in (run / "figures", *(p for p in (tmp_path / "cache").rglob("*") if p.is_dir())):
        assert file_mode(folder) == 0o775, folder
