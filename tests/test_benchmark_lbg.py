"""The benchmark's LBG part: run alone with parts=[lbg], both LBG variants against KMeans."""

import importlib.util

import pytest

from hmmskill.io.cache import ArrayCache
from hmmskill.io.recording import Recording
from studies._app.run import RunContext
from studies.benchmark import study as benchmark
from studies.benchmark.schema import BenchmarkStudy

HAVE_SKLEARN = importlib.util.find_spec("sklearn") is not None


def run_lbg_part(tmp_path, **settings):
    study = BenchmarkStudy(parts=["lbg"], lbg_vectors=600, lbg_levels=16, lbg_repeats=1,
                           **settings)
    with Recording(tmp_path / "recording.rrd", "test", "bench",
                   blueprint=benchmark.blueprint()) as recording:
        ctx = RunContext(tmp_path, 0, "smoke", ArrayCache(tmp_path / "cache", enabled=False),
                         recording)
        benchmark.run(study, ctx)
    return ctx.results.to_frame().set_index("quantity")


@pytest.mark.skipif(not HAVE_SKLEARN, reason="needs scikit-learn")
def test_the_lbg_part_alone_compares_both_variants_with_kmeans(tmp_path):
    table = run_lbg_part(tmp_path, lbg_final_tol=0.0)

    def value(quantity):
        return float(table.loc[f"lbg/16_levels/{quantity}", "reproduced"])

    # No HMM or simulator timings: only LBG's and KMeans's
    timed = table.index[table.index.str.endswith("_s")]
    assert set(timed) == {f"lbg/16_levels/{impl}_s" for impl in ("lbg", "lbg_refined",
                                                                 "kmeans")}
    for prefix, impl in (("", "lbg"), ("refined_", "lbg_refined")):
        assert value(f"{prefix}distortion_ratio") == pytest.approx(
            value(f"{impl}_distortion") / value("kmeans_distortion"), rel=1e-12)
        assert value(f"{prefix}speedup") == pytest.approx(
            value("kmeans_s") / value(f"{impl}_s"), rel=1e-12)
    # The refinement runs on from where the stages end: more iterations, lower distortion
    assert value("lbg_refined_lloyd_iterations") > value("lbg_lloyd_iterations")
    assert value("lbg_refined_distortion") < value("lbg_distortion")
    assert "shift_rounds=3, final_tol=0" in table.loc["lbg/16_levels/refined_speedup", "note"]


@pytest.mark.parametrize("field, value", [("parts", []), ("parts", ["lbg", "gpu"]),
                                          ("lbg_final_tol", -1.0), ("lbg_shift_rounds", -1)])
def test_bad_lbg_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"study.{field}"):
        BenchmarkStudy(**{field: value})
