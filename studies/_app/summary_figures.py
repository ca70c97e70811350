"""Figures of a sweep: ours across seeds beside the paper, and quantities against a swept key.

Both take the long table of ``summary.values`` (one row per run and quantity).
"""

from __future__ import annotations

import math
import textwrap

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .summary import is_binary, override_key, override_value  # noqa: E402

MAX_PANELS = 48
HEADLINE = ("sigma/", "symmetric/", "auc/")


def paper_number(paper: str) -> float | None:
    """The paper's value as a number, or None where it printed words ("about 6")."""
    try:
        value = float(paper)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def is_headline(quantity: str, paper: str) -> bool:
    """What a sweep plot shows: beside a paper value, a finding, or a top-level sigma/AUC."""
    return bool(paper) or is_binary(quantity) or (
        quantity.startswith(HEADLINE) and quantity.count("/") == 1)


def _grid(n: int, width: float = 3.0, height: float = 2.5):
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows),
                             squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _title(quantity: str, extra: str = "") -> str:
    """The quantity broken at ``/`` into lines of at most 36 characters, then ``extra``."""
    lines = [""]
    for part in quantity.split("/"):
        piece = part if not lines[-1] else "/" + part
        if lines[-1] and len(lines[-1]) + len(piece) > 36:
            lines.append(piece)
        else:
            lines[-1] += piece
    return "\n".join((lines + textwrap.wrap(extra, 40))[:4])


def _legend_below(fig, handles, ncol: int, fontsize: int) -> None:
    """The figure's legend below its panels (``save_figure`` saves the whole drawing),
    where it covers none."""
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
               fontsize=fontsize, frameon=False)


def _distinct_overrides(overrides: list[tuple[str, ...]]) -> list[str]:
    """Each group's overrides that not every group shares, keys shortened (x labels)."""
    common = set.intersection(*(set(o) for o in overrides)) if overrides else set()

    def short(o: str) -> str:
        return f"{override_key(o).rsplit('.', 1)[-1]}={override_value(o)}"

    return ["\n".join(short(x) for x in o if x not in common) or " ".join(o)
            for o in overrides]


def run_intervals(long: pd.DataFrame, quantity: str) -> pd.DataFrame:
    """Each run's interval of ``quantity`` (its ``QUANTITY/ci_low`` and ``/ci_high``
    rows, as the toy, driving and validate studies write them), indexed by run; empty
    where the runs have none."""
    bounds = {side: long[long["quantity"] == f"{quantity}/ci_{side}"].set_index("run")["value"]
              for side in ("low", "high")}
    return pd.DataFrame(bounds).dropna()


def spread_figure(long: pd.DataFrame, study: str, overrides_of: dict[str, tuple]):
    """The study's headline quantities (``is_headline``: beside a paper value, a finding,
    a top-level sigma or AUC) across seeds: a box and points per group, a finding as
    the share of runs where it holds (k/n bars). A run's point carries its interval
    where the run wrote one (``run_intervals``). Quantities that are the same in every
    run (sigma 1 by definition, a setting) are left out and counted in the title.

    ``overrides_of`` maps a group to its overrides. A numeric paper value is a red line;
    a worded one ("close to 1") is in the title. None if the study has no such quantity.
    """
    data = everything = long[long["study"] == study]
    data = data[[is_headline(q, p) for q, p in zip(data["quantity"], data["paper"])]]
    # the same value in two or more runs (with one run, nothing is seen to be constant)
    spread = data.groupby("quantity")["value"].agg(["nunique", "size"])
    constant = [q for q, (n, size) in spread.iterrows()
                if n == 1 and size > 1 and not is_binary(q)]
    data = data[~data["quantity"].isin(constant)]
    quantities = list(dict.fromkeys(data["quantity"]))[:MAX_PANELS]
    if not quantities:
        return None
    groups = list(dict.fromkeys(data["group"]))
    labels = _distinct_overrides([overrides_of[g] for g in groups])
    rng = np.random.default_rng(0)  # jitter only
    fig, axes = _grid(len(quantities))
    with_intervals = False
    for ax, quantity in zip(axes, quantities):
        rows = data[data["quantity"] == quantity]
        series = [rows.loc[rows["group"] == g, "value"].to_numpy(dtype=float)
                  for g in groups]
        runs = [rows.loc[rows["group"] == g, "run"].to_numpy() for g in groups]
        intervals = run_intervals(everything, quantity)
        positions = np.arange(len(groups))
        if is_binary(quantity):  # k of n runs: a bar of the share, its count on it
            shares = [(s == 1).mean() if s.size else 0.0 for s in series]
            ax.bar(positions, shares, 0.5, color="tab:blue", alpha=0.8)
            for pos, s, share in zip(positions, series, shares):
                ax.text(pos, min(share, 0.85) + 0.04, f"{int((s == 1).sum())}/{s.size}",
                        ha="center", fontsize=8)
            ax.set_ylim(0, 1.05)
            ax.set_ylabel("share of runs where it holds", fontsize=6)
        else:
            ax.boxplot([s if s.size else [np.nan] for s in series], positions=positions,
                       widths=0.5, showfliers=False, medianprops={"color": "tab:blue"})
            for pos, s, names in zip(positions, series, runs):
                x = pos + rng.uniform(-0.12, 0.12, s.size)
                ax.plot(x, s, "o", ms=4, alpha=0.7, color="tab:blue")
                inside = np.isin(names, intervals.index)
                if inside.any():
                    with_intervals = True
                    bounds = intervals.loc[names[inside]]
                    ax.errorbar(x[inside], s[inside], fmt="none", ecolor="tab:blue",
                                elinewidth=0.8, alpha=0.5, capsize=1.5,
                                yerr=[s[inside] - bounds["low"].to_numpy(),
                                      bounds["high"].to_numpy() - s[inside]])
        paper = " | ".join(p for p in dict.fromkeys(rows["paper"]) if p)
        number = paper_number(paper)
        extra = f"paper: {paper}" if paper else ""
        if number is not None and not is_binary(quantity):
            ax.axhline(number, color="tab:red", ls="--", lw=1.2, label="paper")
        ax.set_title(_title(quantity, extra), fontsize=8)
        ax.set_xticks(positions, labels if len(groups) > 1 else [""], fontsize=6,
                      rotation=30 if len(groups) > 2 else 0, ha="right" if len(groups) > 2
                      else "center")
        ax.tick_params(axis="y", labelsize=7)
    with_paper = bool((data["paper"] != "").any())  # a user's own data has no paper
    drawn = any(paper_number(p) is not None for q, p in zip(data["quantity"], data["paper"])
                if not is_binary(q))  # a red line somewhere
    handles = [plt.Line2D([], [], color="tab:red", ls="--", label="paper")] * drawn + [
        plt.Line2D([], [], color="tab:blue", marker="o", ls="", label="ours, one seed")] + [
        plt.Line2D([], [], color="tab:blue", marker="|", ms=10, ls="", alpha=0.5,
                   label="its interval (the run's bootstrap)")] * with_intervals
    _legend_below(fig, handles, ncol=len(handles), fontsize=8)
    n_runs = data.groupby("group")["run"].nunique()
    dropped = (f"; {len(constant)} {'quantity' if len(constant) == 1 else 'quantities'} "
               "the same in every run not drawn") if constant else ""
    counts = list(n_runs.reindex(groups))
    runs = "run" if counts == [1] else "runs"
    fig.suptitle(f"{study}: ours across seeds{' beside the paper' * with_paper} "
                 f"({', '.join(str(n) for n in counts)} {runs} per group{dropped})", y=1.0)
    fig.tight_layout()
    return fig


def _x_positions(values: list[str]):
    """Numeric positions if every value is a number, else one slot per value."""
    numbers = [paper_number(v) for v in values]
    if all(n is not None for n in numbers):
        ticks = sorted(set(numbers))
        return numbers, ticks, [f"{t:g}" for t in ticks]
    order = list(dict.fromkeys(values))
    return [order.index(v) for v in values], list(range(len(order))), order


def _log_scale(ticks) -> bool:
    """Sizes swept by doubling (8, 16, 32) read better on a log axis."""
    numeric = all(isinstance(t, float) for t in ticks)
    return numeric and len(ticks) > 2 and min(ticks) > 0 and max(ticks) / min(ticks) >= 8


def sweep_figure(long: pd.DataFrame, study: str, key: str, overrides_of: dict[str, tuple]):
    """Every headline quantity against the swept ``key``: a line per seed, the median bold.

    ``overrides_of`` maps each of the study's groups to its overrides; groups that also
    differ in another key are drawn in their own colour.
    """
    data = long[(long["study"] == study) & long["group"].isin(overrides_of)].copy()
    data = data[[is_headline(q, p) for q, p in zip(data["quantity"], data["paper"])]]
    quantities = list(dict.fromkeys(data["quantity"]))[:MAX_PANELS]
    if not quantities:
        return None
    data["x_value"] = data["group"].map(lambda g: group_value(overrides_of[g], key))
    data["family"] = data["group"].map(
        lambda g: " ".join(o for o in overrides_of[g] if override_key(o) != key))
    x, ticks, tick_labels = _x_positions(list(data["x_value"]))
    data["x"] = x
    log_x = _log_scale(ticks)
    families = list(dict.fromkeys(data["family"]))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, axes = _grid(len(quantities), width=3.2)
    for ax, quantity in zip(axes, quantities):
        rows = data[data["quantity"] == quantity]
        for i, family in enumerate(families):
            colour = colours[i % len(colours)]
            part = rows[rows["family"] == family]
            for _, seed_rows in part.groupby("seed"):
                seed_rows = seed_rows.sort_values("x")
                ax.plot(seed_rows["x"], seed_rows["value"], "o-", color=colour, lw=0.7,
                        ms=3, alpha=0.45)
            median = part.groupby("x")["value"].median()
            ax.plot(median.index, median.to_numpy(), "-", color=colour, lw=2.2,
                    label=family if len(families) > 1 else None)
        paper = " | ".join(dict.fromkeys(rows["paper"]))
        number = paper_number(paper)
        if number is not None:
            ax.axhline(number, color="tab:red", ls="--", lw=1.0)
        ax.set_title(_title(quantity, "" if number is not None or not paper
                            else f"paper: {paper}"), fontsize=8)
        if log_x:
            ax.set_xscale("log")
            ax.minorticks_off()
        ax.set_xticks(ticks, tick_labels, fontsize=7)
        ax.tick_params(axis="y", labelsize=7)
        ax.set_xlabel(key, fontsize=7)
    handles = [plt.Line2D([], [], color="0.4", marker="o", lw=0.7, alpha=0.5,
                          label="one seed"),
               plt.Line2D([], [], color="0.4", lw=2.2, label="median over seeds")]
    if any(paper_number(p) is not None for p in data["paper"]):
        handles.append(plt.Line2D([], [], color="tab:red", ls="--", label="paper"))
    if len(families) > 1:
        handles += [plt.Line2D([], [], color=colours[i % len(colours)], lw=2.2, label=f)
                    for i, f in enumerate(families)]
    _legend_below(fig, handles, ncol=min(len(handles), 4), fontsize=7)
    fig.suptitle(f"{study}: headline quantities against {key}", y=1.0)
    fig.tight_layout()
    return fig


def group_value(overrides: tuple[str, ...], key: str) -> str:
    """The value a group's ``overrides`` give ``key``, or ``(default)``."""
    for override in overrides:
        if override_key(override) == key:
            return override_value(override)
    return "(default)"
