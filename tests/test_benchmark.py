"""The benchmark study, run for real at smoke scale, with and without the references."""

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hmmskill.io.cache import ArrayCache
from hmmskill.io.recording import Recording, read_row_counts
from studies._app.run import RunContext
from studies.benchmark import kernels, timing
from studies.benchmark import study as benchmark
from studies.benchmark.schema import OURS, BenchmarkStudy
from studies.benchmark.timing import Timing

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
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)  # a hang guard
    assert proc.returncode == 0, proc.stderr[-3000:]
    table = pd.read_csv(out / "results.csv").set_index("quantity")
    return out, table, proc.stdout + proc.stderr


def timings(table: pd.DataFrame) -> pd.Series:
    rows = table[table.index.str.endswith("_s")]
    return pd.to_numeric(rows["reproduced"])


CASES = [f"{case}/{topology}" for case in ("hmm_batch", "hmm_long")
         for topology in ("ergodic", "bakis")]


@pytest.mark.skipif(not HAVE_REFERENCES, reason="needs hmmlearn and scikit-learn")
def test_smoke_run_times_ours_against_the_references(tmp_path):
    out, table, _ = run_benchmark(tmp_path)
    times = timings(table)

    def value(quantity):
        return float(table.loc[quantity, "reproduced"])

    impls = [*OURS, "hmmlearn"]
    expected = [f"{case}/{task}/{impl}_s" for case in CASES for task in ("fit", "score")
                for impl in impls]
    expected += [f"hmm_streams/{task}/{impl}{suffix}_s" for task in ("fit", "score")
                 for impl in OURS for suffix in ("", "_1stream_x7")]
    expected += ["lbg/64_levels/lbg_s", "lbg/64_levels/kmeans_s",
                 "scaling/score_10000/numba_s", "scaling/score_100000/numba_s"]
    assert set(expected) <= set(times.index)
    assert all(math.isfinite(t) and t > 0 for t in times)

    for case in CASES:
        for impl in OURS:
            for task in ("score", "fit"):
                rel = value(f"{case}/loglik_rel_diff/{task}_{impl}")
                assert 0 <= rel < 1e-12, (case, impl, task, rel)
                # hmmlearn's time over ours, both as the run measured and reported them
                assert value(f"{case}/{task}/speedup_{impl}") == pytest.approx(
                    times[f"{case}/{task}/hmmlearn_s"] / times[f"{case}/{task}/{impl}_s"],
                    rel=1e-9)
            diff = value(f"{case}/fit_params_max_abs_diff/{impl}")
            assert diff < 1e-8, (case, impl, diff)
        symbols = 20 * 400 if case.startswith("hmm_batch") else 10_000
        for task, work in (("fit", symbols * 5 * 10), ("score", symbols * 5)):
            assert value(f"{case}/{task}/ns_per_symbol_state_numba") == pytest.approx(
                times[f"{case}/{task}/numba_s"] * 1e9 / work, rel=1e-9)
            assert 0 < value(f"{case}/{task}/limit_share_numba") <= 1, (case, task)
        assert math.isfinite(value(f"{case}/fit/fixed_cost_iterations_numba"))
    assert value("machine/dependent_op_ns") > value("machine/multiply_add_ns") > 0
    assert value("scaling/ns_per_symbol_ratio") == pytest.approx(
        value("scaling/score_100000/ns_per_symbol") / value("scaling/score_10000/ns_per_symbol"))
    for quantity in ("lbg_distortion", "kmeans_distortion", "distortion_ratio"):
        assert value(f"lbg/64_levels/{quantity}") > 0
    assert table["paper"].isna().all()  # a benchmark has nothing in the papers to match
    # a control step's parts: MuJoCo alone < the car's physics < the whole step
    step, physics, bare = (value(f"sim/driving/{p}_us_per_step")
                           for p in ("dm_control/step", "physics", "mj_step"))
    assert 0 < bare < physics < step
    assert physics == pytest.approx(times["sim/driving_physics/python_tyres_s"] * 1e6
                                    / (times["sim/driving/dm_control_s"] * 1e6 / step),
                                    rel=1e-9)
    assert value("sim/driving/dm_control/python_share") == pytest.approx(1 - bare / step,
                                                                         rel=1e-9)
    # the compiled loop: the same drive, its time beside the reference's
    assert value("sim/driving/compiled_speedup") == pytest.approx(
        times["sim/driving/dm_control_s"] / times["sim/driving/compiled_s"], rel=1e-9)
    assert value("sim/driving/compiled/realtime_factor") == pytest.approx(
        0.02 * 1e6 / value("sim/driving/compiled/step_us_per_step"), rel=1e-9)
    assert value("sim/driving/batched/car_seconds_per_second") > 0
    assert value("sim/sm2/compiled_speedup") == pytest.approx(
        times["sim/sm2/dm_control_s"] / times["sim/sm2/compiled_s"], rel=1e-9)

    assert (out / "figures" / "benchmark_times.png").stat().st_size > 0
    counts = read_row_counts(out / "recording.rrd")
    assert counts["/benchmark/hmm_batch/bakis/fit/hmmlearn"] == 1
    assert sum(p.startswith("/benchmark/") for p in counts) == len(times)


def test_the_memory_bound_holds_what_a_call_allocates():
    """``_peak_rise_bytes`` is an upper bound: at least the bytes a call touches at once,
    and less than that for a call that allocates nothing (in a fresh process: the bound
    of any call includes the process's earlier peak, here that of its imports), even
    when the process was started by a larger one (Linux carries ``ru_maxrss`` over fork
    and exec: this test's process holds 0.8 GB while it starts the measuring one)."""
    size = 600_000_000
    code = ("import numpy as np; from studies.benchmark.timing import peak_rise_bytes as rise; "
            f"print(rise(lambda: None), rise(lambda: np.ones({size} // 8).sum()))")
    held = np.ones(800_000_000 // 8)  # resident: written by ones
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=Path(__file__).resolve().parents[1])
    del held
    nothing, allocated = (int(v) for v in out.stdout.split())
    assert allocated >= 0.99 * size > nothing  # (ru_maxrss counts whole KiB)


def test_the_limit_counts_the_band_and_the_chains():
    bakis = np.triu(np.tril(np.ones((5, 5)), 2))  # 12 transitions, 3 terms a column
    limits = kernels._limit_ns(bakis, 1, (0.01, 1.0))
    assert limits == {"score": 4.0, "fit": 8.0}  # latency-bound: 2 + ceil(log2 3) ops
    assert kernels._limit_ns(bakis, 2, (0.01, 1.0))["score"] == 2.0  # two chains
    ergodic = np.ones((5, 5))
    assert kernels._limit_ns(ergodic, 1, (1.0, 0.1)) == {"score": 25.0, "fit": 75.0}


def test_without_references_our_timings_are_still_written(tmp_path):
    # Packages that fail to import stand in for hmmlearn and scikit-learn not installed.
    blocked = tmp_path / "blocked"
    for name in ("hmmlearn", "sklearn"):
        (blocked / name).mkdir(parents=True)
        (blocked / name / "__init__.py").write_text(f"raise ImportError('no {name}')\n")
    # the two parts that use the references (the others never import them)
    out, table, log = run_benchmark(tmp_path, "study.parts=[hmm,lbg]", pythonpath=str(blocked))
    times = timings(table)
    assert not any("hmmlearn" in q or "kmeans" in q for q in times.index)
    assert {"hmm_batch/bakis/fit/numba_s", "hmm_long/ergodic/score/numpy_s",
            "lbg/64_levels/lbg_s"} <= set(times.index)
    assert all(math.isfinite(t) and t > 0 for t in times)
    for name in ("hmmlearn", "sklearn"):
        assert table.loc[f"reference/{name}", "reproduced"] == "missing"
        assert "pip install hmmlearn scikit-learn" in table.loc[f"reference/{name}", "note"]
    assert "pip install hmmlearn scikit-learn" in log
    assert (out / "figures" / "benchmark_times.png").exists()


def test_a_timing_repeats_short_calls_until_they_add_up_to_min_seconds():
    """Each call takes 1/64 s of the fake clock (read before and after it): with
    min_seconds 0.05, four calls are timed after the warm-up (3/64 < 0.05 <= 4/64);
    with more repeats than that, the repeats decide."""
    ticks = iter(np.arange(0, 10_000) / 64)
    calls = []

    def fn():
        calls.append(1)
        return len(calls)

    study = BenchmarkStudy(repeats=1, min_seconds=0.05)
    seconds, last = study.timed(fn, clock=lambda: float(next(ticks)))
    assert (seconds, last) == (1 / 64, 5)  # the warm-up and 4 timed calls
    calls.clear()
    assert study.timed(fn, repeats=8, clock=lambda: float(next(ticks)))[1] == 9


@pytest.mark.parametrize("field, value", [("repeats", 0), ("lbg_dims", 1),
                                          ("lbg_levels", 10**6), ("sequence_length", 1),
                                          ("topologies", ["left"]), ("topologies", []),
                                          ("em_iterations", 0), ("scaling_lengths", [1]),
                                          ("min_seconds", -1.0)])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"study.{field}"):
        BenchmarkStudy(**{field: value})


def test_a_simulator_benchmark_needs_only_a_function_in_the_list(tmp_path, monkeypatch):
    def fake_world(study, ctx):
        seconds, steps = timing.best_seconds(lambda: sum(range(1000)), study.repeats)
        return [Timing("sim/fake_world", "python", seconds, f"{steps} summed")]

    monkeypatch.setattr(benchmark, "SIMULATOR_BENCHMARKS", (fake_world,))
    tiny = BenchmarkStudy(n_symbols=8, n_sequences=3, sequence_length=20, long_length=50,
                          n_streams=2, repeats=1, lbg_vectors=200, lbg_levels=4,
                          lbg_repeats=1, em_iterations=2, scaling_lengths=[100, 1000],
                          kernel_states=[2], parts=["simulators"])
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


def test_kernels_part_times_generated_against_generic_kernels(tmp_path):
    """Where generated kernels stop paying: for each state count, the generated kernel
    compiled in a fresh folder and timed beside the generic one, the same numbers from
    both, and the speed-up the ratio of the two times."""
    _, table, log = run_benchmark(tmp_path, "study.parts=[kernels]")

    def value(quantity):
        return float(table.loc[quantity, "reproduced"])

    # Bakis with jumps of up to 2: 1 + 2 + 3 + 3 transitions into 4 states
    terms = {("ergodic", 2): 4, ("ergodic", 4): 16, ("bakis", 2): 3, ("bakis", 4): 9}
    for (topology, N), written in terms.items():
        key = f"kernels/{topology}/n{N}"
        assert value(f"{key}/terms") == written
        assert value(f"{key}/generated_chosen") == 1
        assert value(f"{key}/compile_seconds") > 0
        assert value(f"{key}/loglik_rel_diff") < 1e-12
        assert value(f"{key}/generated_speedup") == pytest.approx(
            value(f"{key}/generic_ns") / value(f"{key}/generated_ns"), rel=1e-9)
    assert "generating and compiling 16 terms" in log
    assert not any(q.startswith(("hmm_", "lbg/", "sim/")) for q in table.index)
