"""LBG (defaults and refined) against scikit-learn's KMeans on vectors with structure."""

from __future__ import annotations

import logging

import numpy as np
from scipy.signal import lfilter

from hmmskill.spectra import short_time_spectra
from hmmskill.vq import LBG, nearest

from .._app.run import RunContext
from .schema import BenchmarkStudy
from .timing import Timing, reference

log = logging.getLogger(__name__)


def structured_vectors(n: int, dims: int, rng: np.random.Generator) -> np.ndarray:
    """n short-time amplitude spectra (dims bins) of a switching AR(2) process.

    Segments of 100-2000 samples, each from one of six resonances (pole radius
    0.85-0.98 at six frequencies), so the vectors cluster as a real signal's do.
    """
    hop = dims // 2
    total = (n - 1) * hop + dims
    angles = np.linspace(0.1, 0.9, 6) * np.pi
    radii = rng.uniform(0.85, 0.98, size=6)
    parts, length = [], 0
    while length < total:
        k = rng.integers(6)
        seg = int(rng.integers(100, 2000))
        a = [1.0, -2 * radii[k] * np.cos(angles[k]), radii[k] ** 2]
        parts.append(lfilter([1.0], a, rng.standard_normal(seg)))
        length += seg
    x = np.concatenate(parts)[:total, None]
    spectra = short_time_spectra(x, window=dims, hop=hop, spectrum="amplitude",
                                 fft_mode="twosided")
    return spectra.reshape(n, dims)


def lbg_benchmark(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """LBG with its defaults and refined (shifts, final_tol), each against one KMeans fit."""
    with_sklearn = reference("sklearn", ctx)
    X = structured_vectors(study.lbg_vectors, study.lbg_dims, ctx.rng("bench/lbg_data"))
    task = f"lbg/{study.lbg_levels}_levels"
    note = (f"{study.lbg_vectors} vectors of {study.lbg_dims} dims (spectra of a switching "
            f"AR(2) process); best of {study.lbg_repeats} fits, CPU time, one thread each")
    seed = ctx.seed_for("bench/lbg")
    refined = {"shift_rounds": study.lbg_shift_rounds, "final_tol": study.lbg_final_tol}
    variants = {"lbg": ("default settings", {}),
                "lbg_refined": (", ".join(f"{k}={v:g}" for k, v in refined.items()), refined)}
    LBG(4, **refined).fit(X[:64])  # loads the refinement's compiled kernels, untimed
    timings, fitted = [], {}
    for impl, (label, options) in variants.items():
        seconds, lbg = study.timed(
            lambda kw=options: LBG(study.lbg_levels, random_state=seed, **kw).fit(X),
            study.lbg_repeats, warmup=False)
        fitted[impl] = (seconds, float(nearest(X, lbg.codebook_)[1].mean()))
        ctx.results.add(f"{task}/{impl}_distortion", fitted[impl][1],
                        note=f"LBG, {label}: mean squared distance to the nearest codeword")
        ctx.results.add(f"{task}/{impl}_lloyd_iterations", lbg.n_iter_,
                        note=f"LBG, {label}: Lloyd iterations over all stages")
        log.info("benchmark LBG (%s): %.3f s, %d iterations, distortion %.5g", label,
                 seconds, lbg.n_iter_, fitted[impl][1])
        timings.append(Timing(task, impl, seconds, f"LBG, {label}; {note}"))
    if not with_sklearn:
        return timings
    from sklearn.cluster import KMeans

    km_s, km = study.timed(
        lambda: KMeans(study.lbg_levels, n_init=1, random_state=seed).fit(X),
        study.lbg_repeats, warmup=False)
    km_d = float(nearest(X, km.cluster_centers_)[1].mean())
    ctx.results.add(f"{task}/kmeans_distortion", km_d, note="mean squared distance to the "
                    "nearest centre, KMeans(n_init=1), k-means++ initialization")
    ctx.results.add(f"{task}/kmeans_iterations", km.n_iter_, note="KMeans's Lloyd iterations")
    for impl, (label, _) in variants.items():
        prefix = "" if impl == "lbg" else "refined_"
        seconds, distortion = fitted[impl]
        ctx.results.add(f"{task}/{prefix}distortion_ratio", distortion / km_d,
                        note=f"LBG ({label}) distortion / KMeans distortion (at most 1: "
                             "LBG's codebook is as good or better)")
        ctx.results.add(f"{task}/{prefix}speedup", km_s / seconds,
                        note=f"KMeans time / LBG ({label}) time, one thread each (at "
                             "least 1: LBG is as fast or faster)")
        log.info("benchmark LBG (%s) against KMeans (%.3f s, distortion %.5g): distortion "
                 "ratio %.4f, speed-up %.2f", label, km_s, km_d, distortion / km_d,
                 km_s / seconds)
    return timings + [Timing(task, "kmeans", km_s, note)]
