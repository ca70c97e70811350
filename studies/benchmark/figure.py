"""The benchmark's figure: every timing, ours against the references."""

from __future__ import annotations

import matplotlib.pyplot as plt

from .._app.run import RunContext
from .schema import REFERENCES
from .timing import Timing


def times_figure(timings: list[Timing], ctx: RunContext) -> None:
    """Grouped bars, log seconds: a group per task, a colour per implementation.

    The references are grey; R times a one-stream time is hatched in its backend's colour.
    """
    tasks = list(dict.fromkeys(t.task for t in timings))
    bases = list(dict.fromkeys(_base(t.impl) for t in timings if t.impl not in REFERENCES))
    # tab20 without its greys (grey is the references'): 18 colours, one per backend
    palette = [c for i, c in enumerate(plt.get_cmap("tab20").colors) if i not in (14, 15)]
    colours = dict(zip(bases, palette * (1 + len(bases) // len(palette))))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(tasks)), 4.2))
    labelled = set()
    for g, task in enumerate(tasks):
        group = [t for t in timings if t.task == task]
        width = 0.8 / len(group)
        for k, t in enumerate(group):
            ax.bar(g - 0.4 + width * (k + 0.5), t.seconds, width,
                   color="0.45" if t.impl in REFERENCES else colours[_base(t.impl)],
                   hatch="//" if t.impl != _base(t.impl) else None, edgecolor="white",
                   label=None if t.impl in labelled else t.impl)
            labelled.add(t.impl)
    ax.set_yscale("log")
    ax.set_xticks(range(len(tasks)), tasks, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("seconds, best of repeated calls")
    ax.set_title("Benchmark: ours against hmmlearn and scikit-learn (grey)")
    # outside the axes, right of the last group: no bar hides behind it
    ax.legend(fontsize=7, ncol=1, loc="upper left", bbox_to_anchor=(1.005, 1.0))
    ctx.save_figure(fig, "benchmark_times.png")


def _base(impl: str) -> str:
    """The implementation behind a derived timing ("numba_1stream_x7" -> "numba")."""
    return impl.split("_1stream_x")[0]
