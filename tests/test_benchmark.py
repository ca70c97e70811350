"""The benchmark study, run for real at smoke scale, with and without the references."""

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from hmmskill.io.cache import ArrayCache
from hmmskill.io.recording import Recording, read_row_counts
from studies import benchmark
from studies.app import RunContext
from studies.benchmark import OURS, BenchmarkStudy, Timing

ROOT = Path(__file__).resolve().parents[1]
HAVE_REFERENCES = all(importlib.util.find_spec(m) for m in ("hmmlearn", "sklearn"))


def run_benchmark(tmp_path: Path, *overrides: str, pythonpath: str | None = None):
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path / "xdg"),
               XDG_DATA_HOME=str(tmp_path / "xdg"))
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join([pythonpath, env.get("PYTHONPATH", "")])
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "studies", "study=benchmark", "scale=smoke",
         f"hydra.run.dir={out}", f"cache_dir={tmp_path / 'cache'}", *overrides],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    table = pd.read_csv(out / "results.csv").set_index("quantity")
    return out, table, proc.stdout + proc.stderr


def timings(table: pd.DataFrame) -> pd.Series:
    rows = table[table.index.str.endswith("_s")]
    return pd.to_numeric(rows["reproduced"])


@pytest.mark.skipif(not HAVE_REFERENCES, reason="needs hmmlearn and scikit-learn")
def test_smoke_run_times_ours_against_the_references(tmp_path):
    out, table, _ = run_benchmark(tmp_path)
    times = timings(table)
    impls = [*OURS, "hmmlearn"]
    expected = [f"{case}/{task}/{impl}_s" for case in ("hmm_batch", "hmm_long")
                for task in ("em_step", "score") for impl in impls]
    expected += [f"hmm_streams/{task}/{impl}{suffix}_s" for task in ("em_step", "score")
                 for impl in OURS for suffix in ("", "_1stream_x7")]
    expected += ["lbg/64_levels/lbg_s", "lbg/64_levels/kmeans_s"]
    assert set(expected) <= set(times.index)
    assert all(math.isfinite(t) and t > 0 for t in times)

    for case in ("hmm_batch", "hmm_long"):
        for impl in OURS:
            for task in ("score", "em_step"):
                rel = float(table.loc[f"{case}/loglik_rel_diff/{task}_{impl}", "reproduced"])
                assert 0 <= rel < 1e-8, (case, impl, task, rel)
                speedup = float(table.loc[f"{case}/{task}/speedup_{impl}", "reproduced"])
                # hmmlearn's time over ours, both as the run measured and reported them
                assert speedup == pytest.approx(times[f"{case}/{task}/hmmlearn_s"]
                                                / times[f"{case}/{task}/{impl}_s"], rel=1e-9)
            diff = float(table.loc[f"{case}/em_params_max_abs_diff/{impl}", "reproduced"])
            assert diff < 1e-8, (case, impl, diff)
    for quantity in ("lbg_distortion", "kmeans_distortion", "distortion_ratio"):
        assert float(table.loc[f"lbg/64_levels/{quantity}", "reproduced"]) > 0
    assert table["paper"].isna().all()  # a benchmark has nothing in the papers to match

    assert (out / "figures" / "benchmark_times.png").stat().st_size > 0
    counts = read_row_counts(out / "recording.rrd")
    assert counts["/benchmark/hmm_batch/em_step/hmmlearn"] == 1
    assert sum(p.startswith("/benchmark/") for p in counts) == len(times)


def test_without_references_our_timings_are_still_written(tmp_path):
    # Packages that fail to import stand in for hmmlearn and scikit-learn not installed.
    blocked = tmp_path / "blocked"
    for name in ("hmmlearn", "sklearn"):
        (blocked / name).mkdir(parents=True)
        (blocked / name / "__init__.py").write_text(f"raise ImportError('no {name}')\n")
    out, table, log = run_benchmark(tmp_path, pythonpath=str(blocked))
    times = timings(table)
    assert not any("hmmlearn" in q or "kmeans" in q for q in times.index)
    assert {"hmm_batch/em_step/numba_s", "hmm_long/score/numpy_s",
            "lbg/64_levels/lbg_s"} <= set(times.index)
    assert all(math.isfinite(t) and t > 0 for t in times)
    for name in ("hmmlearn", "sklearn"):
        assert table.loc[f"reference/{name}", "reproduced"] == "missing"
        assert "pip install hmmlearn scikit-learn" in table.loc[f"reference/{name}", "note"]
    assert "pip install hmmlearn scikit-learn" in log
    assert (out / "figures" / "benchmark_times.png").exists()


@pytest.mark.parametrize("field, value", [("repeats", 0), ("lbg_dims", 1),
                                          ("lbg_levels", 10**6), ("sequence_length", 1)])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"study.{field}"):
        BenchmarkStudy(**{field: value})


def test_a_simulator_benchmark_needs_only_a_function_in_the_list(tmp_path, monkeypatch):
    def fake_world(study, ctx):
        seconds, steps = benchmark.median_seconds(lambda: sum(range(1000)), study.repeats)
        return [Timing("sim/fake_world", "python", seconds, f"{steps} summed")]

    monkeypatch.setattr(benchmark, "SIMULATOR_BENCHMARKS", (fake_world,))
    tiny = BenchmarkStudy(n_symbols=8, n_sequences=3, sequence_length=20, long_length=50,
                          n_streams=2, repeats=1, lbg_vectors=200, lbg_levels=4,
                          lbg_repeats=1)
    with Recording(tmp_path / "recording.rrd", "test", "bench",
                   blueprint=benchmark.blueprint()) as recording:
        ctx = RunContext(tmp_path, 0, "smoke", ArrayCache(tmp_path / "cache", enabled=False),
                         recording)
        benchmark.run(tiny, ctx)
    table = ctx.results.to_frame().set_index("quantity")
    assert table.loc["sim/fake_world/python_s", "note"] == "499500 summed"
    assert table.loc["sim/fake_world/python_s", "reproduced"] > 0
    assert "/benchmark/sim/fake_world/python" in read_row_counts(tmp_path / "recording.rrd")
    assert (tmp_path / "figures" / "benchmark_times.png").exists()
