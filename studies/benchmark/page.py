"""The measured half of ``docs/benchmark.md``, written from one committed benchmark run
(``docs/results/benchmark.csv``, its ``results.csv``, and ``benchmark.json``: the
command, commit, machine and study settings that made it) by ``python -m studies.docs``,
so that the page's every timing is that run's."""

from __future__ import annotations

import pandas as pd

from .._app.markdown import table

CASES = [(size, topology, what) for what in ("fit", "score") for size in ("batch", "long")
         for topology in ("ergodic", "bakis")]
BACKENDS = ("numba_parallel", "numpy")


def _g(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}"


def _ms(seconds: float) -> str:
    return f"{_g(seconds * 1e3)} ms"


def _range(values, suffix: str = "x") -> str:
    low, high = min(values), max(values)
    return f"{low:.1f}{suffix}" if f"{low:.1f}" == f"{high:.1f}" else \
        f"{low:.1f}-{high:.1f}{suffix}"


class Results:
    """A run's results.csv by quantity."""

    def __init__(self, frame: pd.DataFrame):
        self.values = dict(zip(frame["quantity"], frame["reproduced"]))

    def __call__(self, quantity: str) -> float:
        return float(self.values[quantity])

    def has(self, quantity: str) -> bool:
        return quantity in self.values

    def names(self, prefix: str) -> list[str]:
        return [q for q in self.values if q.startswith(prefix)]


def _sizes(config: dict) -> dict[str, str]:
    return {"batch": f"{config['n_sequences']} x {config['sequence_length']:,}",
            "long": f"1 x {config['long_length']:,}"}


def hmm_part(r: Results, config: dict) -> list[str]:
    sizes = _sizes(config)
    rows, speedups = [], []
    for size, topology, what in CASES:
        key = f"hmm_{size}/{topology}/{what}"
        speedups.append(r(f"{key}/speedup_numba"))
        per = " an iteration" if what == "fit" else ""
        rows.append([f"{what}, {sizes[size]}, {topology}", _ms(r(f"{key}/numba_s")),
                     _ms(r(f"{key}/hmmlearn_s")), f"**{r(f'{key}/speedup_numba'):.1f}x**",
                     f"{_g(r(f'{key}/ns_per_symbol_state_numba'))} / "
                     f"{_g(r(f'{key}/ns_per_symbol_state_hmmlearn'))}{per}",
                     f"{r(f'{key}/limit_share_numba'):.0%}"])
    loglik = [r(q) for q in r.names("hmm_") if "/loglik_rel_diff/" in q and
              q.endswith("_numba")]
    params = [r(q) for q in r.names("hmm_") if q.endswith("fit_params_max_abs_diff/numba")]
    fixed = [r(q) for q in r.names("hmm_") if q.endswith("fixed_cost_iterations_numba")]
    others = []
    for backend in BACKENDS:
        long = [r(f"hmm_long/{t}/{w}/speedup_{backend}") for _, t, w in CASES[:4]]
        batch = [r(f"hmm_batch/{t}/{w}/speedup_{backend}") for _, t, w in CASES[:4]]
        others.append(f"`{backend}` {_range(long)} hmmlearn's speed on the long sequence "
                      f"and {_range(batch)} on batches")
    lines = [
        f"Ours (`numba`, one thread) against hmmlearn's `CategoricalHMM(implementation="
        f"\"scaling\")`, {config['n_states']} states, {config['n_symbols']} symbols, "
        f"{config['em_iterations']} Baum-Welch iterations a fit:", "",
        *table(["case", "ours", "hmmlearn", "ours vs hmmlearn",
                "ns per symbol and state (ours / hmmlearn)", "share of the machine's limit"],
               rows), "",
        f"- Every case: {_range(speedups)} hmmlearn's speed.",
        f"- Log-likelihoods agree with hmmlearn to {_g(max(loglik), 2)} relative or "
        f"better, the parameters after the fit to {_g(max(params), 2)}.",
        f"- A fit costs {_g(min(fixed), 2)}-{_g(max(fixed), 2)} of an iteration beyond its "
        "iterations (input checks, initialization, conversions; "
        "`fixed_cost_iterations_numba`).",
        f"- The machine's yardsticks: {_g(r('machine/multiply_add_ns'), 2)} ns a "
        f"multiply-add (throughput), {_g(r('machine/dependent_op_ns'), 2)} ns a dependent "
        "one (latency).",
        f"- Other backends: {'; '.join(others)} (`numba_parallel` on the wall clock).",
    ]
    if r.has("hmm_streams/fit/ratio_numba"):
        lines.append(f"- {config['n_streams']} streams of {config['n_symbols']} symbols in "
                     f"one HMM (paper 001's joint space): fit "
                     f"{_ms(r('hmm_streams/fit/numba_s'))} and scoring "
                     f"{_ms(r('hmm_streams/score/numba_s'))}, "
                     f"{r('hmm_streams/fit/ratio_numba'):.1f}x and "
                     f"{r('hmm_streams/score/ratio_numba'):.1f}x faster than "
                     f"{config['n_streams']} one-stream HMMs.")
    lengths = config["scaling_lengths"]
    if all(r.has(f"scaling/score_{n}/ns_per_symbol") for n in lengths):
        per = ", ".join(_g(r(f"scaling/score_{n}/ns_per_symbol"), 2) for n in lengths)
        memory = ", ".join(_g(r(f"scaling/score_{n}/memory_added_mb"), 2) for n in lengths)
        lines.append(f"- Scoring one sequence of {', '.join(f'{n:,}' for n in lengths)} "
                     f"symbols: {per} ns a symbol, adding at most {memory} MB of memory "
                     "at the peak.")
    return lines


SIMULATORS = [
    ("driving", "sim/driving/dm_control_s", "sim/driving/compiled_s",
     "sim/driving/dm_control/realtime_factor", "sim/driving/compiled/realtime_factor",
     "sim/driving/compiled_speedup"),
    ("SM^2", "sim/sm2/dm_control_s", "sim/sm2/compiled_s",
     "sim/sm2/dm_control/realtime_factor", "sim/sm2/compiled/realtime_factor",
     "sim/sm2/compiled_speedup"),
]


def simulators_part(r: Results, config: dict) -> list[str]:
    what = {"driving": f"{config['sim_drive_minutes']:g} min of driving",
            "SM^2": f"{config['sim_operations']} operations"}
    rows = [[f"{world}, {what[world]}", f"{r(slow):.2f} s, {r(slow_rt):.0f}x real time",
             f"{r(fast):.2f} s, {r(fast_rt):.0f}x real time", f"{r(speedup):.1f}x"]
            for world, slow, fast, slow_rt, fast_rt, speedup in SIMULATORS]
    lines = ["Each world in the dm_control loop and compiled, side by side, one core, wall "
             "clock:", "",
             *table(["world", "dm_control loop", "compiled", "speed-up"], rows), ""]
    if r.has("sim/driving/dm_control/python_share"):
        lines.append(
            f"In the dm_control loop {r('sim/driving/dm_control/python_share'):.1%} of a "
            "driving step is Python outside MuJoCo; MuJoCo's `mj_step` alone takes "
            f"{r('sim/driving/mj_step_us_per_step'):.1f} us a control step (4 substeps), "
            f"the compiled loop {r('sim/driving/compiled/step_us_per_step'):.1f} us all "
            f"told; two cars on two threads drive "
            f"{r('sim/driving/batched/car_seconds_per_second'):.0f} car-seconds a second.")
    return lines


def kernels_part(r: Results, config: dict) -> list[str]:
    rows = []
    for topology in config["topologies"]:
        for n in config["kernel_states"]:
            key = f"kernels/{topology}/n{n}"
            generated = r.has(f"{key}/generated_ns")
            rows.append([f"{topology}, {n}", f"{r(f'{key}/terms'):.0f}",
                         "generated" if r(f"{key}/generated_chosen") else "generic",
                         f"{r(f'{key}/compile_seconds'):.1f} s" if generated else "",
                         _g(r(f"{key}/generated_ns")) if generated else "",
                         _g(r(f"{key}/generic_ns")),
                         f"{r(f'{key}/generated_speedup'):.1f}x" if generated else ""])
    diffs = [r(q) for q in r.names("kernels/") if q.endswith("loglik_rel_diff")]
    return [f"Generated against generic kernels, {config['n_sequences']} sequences of "
            f"{config['sequence_length']} symbols, one forward-backward pass, ns per "
            "symbol and state (CPU time; compile time on the wall clock, in a fresh "
            "folder):", "",
            *table(["topology, states", "transitions written out", "the library picks",
                    "compile", "generated", "generic", "generated / generic"], rows), "",
            "Generated and generic kernels' log-likelihoods: " + (
                "identical." if max(diffs) == 0 else
                f"at most {_g(max(diffs), 2)} apart, relative.")]


def lbg_part(r: Results, config: dict) -> list[str]:
    key = f"lbg/{config['lbg_levels']}_levels"
    refined = f"`shift_rounds={config['lbg_shift_rounds']}, final_tol={config['lbg_final_tol']:g}`"
    rows = [["LBG, default settings (the studies' LBG)", f"{r(f'{key}/lbg_s'):.2f} s",
             f"{r(f'{key}/speedup'):.2f}x", f"{r(f'{key}/distortion_ratio'):.3f}"],
            [f"LBG, {refined}", f"{r(f'{key}/lbg_refined_s'):.2f} s",
             f"{r(f'{key}/refined_speedup'):.2f}x",
             f"{r(f'{key}/refined_distortion_ratio'):.3f}"],
            [f"`KMeans(n_init=1)` ({r(f'{key}/kmeans_iterations'):.0f} iterations)",
             f"{r(f'{key}/kmeans_s'):.2f} s", "1", "1"]]
    return [f"LBG at {config['lbg_levels']} levels on {config['lbg_vectors']:,} "
            f"{config['lbg_dims']}-dimensional spectra against scikit-learn's KMeans, one "
            f"thread each, CPU time, best of {config['lbg_repeats']}:", "",
            *table(["", "time", "KMeans's time / this", "distortion / KMeans's"], rows)]


#: part -> (its heading, its text)
PARTS = {"hmm": ("HMM backends", hmm_part), "kernels": ("Generated kernels", kernels_part),
         "lbg": ("LBG against KMeans", lbg_part), "simulators": ("Simulators", simulators_part)}


def measured(frame: pd.DataFrame, meta: dict) -> list[str]:
    """The page's measured section: the run, then a table or two per part it ran."""
    r, config = Results(frame), meta["config"]
    lines = ["<!-- generated by `python -m studies.docs` from benchmark.csv: do not edit -->",
             "", f"One run of `{meta['command']}` at {meta['commit']} on {meta['date']}: "
             f"{meta['machine']}; load average {r('load_average_1min'):.2f} at the start "
             f"and {r('load_average_1min_end'):.2f} at the end. Its every row: "
             "`docs/results/benchmark.csv`."]
    for part in config["parts"]:
        heading, text = PARTS[part]
        lines += ["", f"### {heading}", "", *text(r, config)]
    return lines
