"""Rerun recordings written to ``.rrd`` files, complete only once closed.

One explicit ``RecordingStream`` per run. What is logged stays in rerun's buffer until
``close``, which encodes it with the default blueprint in scratch space in memory, and writes the
bytes atomically (``hmmskill.io.atomic``): a crashed run leaves no ``recording.rrd``
that looks finished. The file is written by Python, not by rerun's file sink
(``stream.save``): when that sink fails to write (a full disk), rerun 0.41's ``save``
waits for good, deaf to SIGTERM and Ctrl-C, while a write from Python raises an
OSError that names the file.

The blueprint is made on ``close``, once the data are known: each time-series view's
value axis gets room above its data for the legend (``legend_room``), so the legend
covers no curve. (A blueprint sent after the data would not be the viewer's default.)
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Self

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .atomic import write_bytes


def _scratch() -> str | None:
    """A folder in memory for rerun's own file writer (None: the system's temp folder)."""
    shm = Path("/dev/shm")
    return str(shm) if shm.is_dir() and os.access(shm, os.W_OK) else None


class Recording:
    """Log time series in bulk and static scene parts; ``close()`` to finish the file."""

    def __init__(self, path: str | os.PathLike, application_id: str, recording_id: str,
                 blueprint: rrb.Blueprint | None = None):
        self.path = Path(path)
        # no sink yet: rerun buffers what is logged until ``close`` encodes it
        self.stream = rr.RecordingStream(application_id, recording_id=recording_id)
        self.blueprint = blueprint
        #: entity -> (lowest, highest) finite value of its series so far
        self.extents: dict[str, tuple[float, float]] = {}

    def series(self, entity: str, values, steps=None, timeline: str = "step",
               seconds_per_step: float | None = None, color=None) -> None:
        """A scalar time series on the ``timeline`` sequence (and ``sim_time`` if timed),
        in ``color`` (RGB) if given, else the viewer's choice."""
        if color is not None:
            self.stream.log(entity, rr.SeriesLines(colors=[color]), static=True)
        values = np.asarray(values, dtype=float)
        steps = np.arange(len(values)) if steps is None else np.asarray(steps)
        indexes = [rr.TimeColumn(timeline, sequence=steps)]
        if seconds_per_step is not None:
            indexes.append(rr.TimeColumn("sim_time", duration=steps * seconds_per_step))
        self.stream.send_columns(entity, indexes=indexes,
                                 columns=rr.Scalars.columns(scalars=values))
        finite = values[np.isfinite(values)]
        if finite.size:
            name = entity.strip("/")
            low, high = self.extents.get(name, (np.inf, -np.inf))
            self.extents[name] = (min(low, float(finite.min())), max(high, float(finite.max())))

    def poses(self, entity: str, translations, quaternions_wxyz=None, steps=None,
              timeline: str = "step", seconds_per_step: float | None = None) -> None:
        """A moving frame: positions (n, 3) and MuJoCo (w, x, y, z) quaternions (n, 4)."""
        translations = np.asarray(translations, dtype=float)
        steps = np.arange(len(translations)) if steps is None else np.asarray(steps)
        indexes = [rr.TimeColumn(timeline, sequence=steps)]
        if seconds_per_step is not None:
            indexes.append(rr.TimeColumn("sim_time", duration=steps * seconds_per_step))
        kwargs = {"translation": translations}
        if quaternions_wxyz is not None:
            q = np.asarray(quaternions_wxyz, dtype=float)
            kwargs["quaternion"] = q[:, [1, 2, 3, 0]]  # rerun wants (x, y, z, w)
        self.stream.send_columns(entity, indexes=indexes,
                                 columns=rr.Transform3D.columns(**kwargs))

    def static(self, entity: str, archetype) -> None:
        self.stream.log(entity, archetype, static=True)

    def bars(self, entity: str, values, abscissa=None) -> None:
        """Values over something other than the recording's time (iterations, ranks,
        arrivals) as a static bar chart, at ``abscissa`` (default 0, 1, ...). Static,
        so a view shows it whatever timeline the viewer is on: a time series on a
        timeline of its own would leave its view empty on the main one."""
        kwargs = {} if abscissa is None else {"abscissa": np.asarray(abscissa, dtype=float)}
        self.stream.log(entity, rr.BarChart(np.asarray(values, dtype=float), **kwargs),
                        static=True)

    def training_curve(self, entity: str, history) -> None:
        """A training log-likelihood per iteration, as bars of its rise from the first
        iteration's (the raw values, all about equally negative, would look flat)."""
        history = np.asarray(history, dtype=float)
        self.bars(entity, history - history[0])

    def frames(self, entity: str, images, steps, timeline: str = "step",
               seconds_per_step: float | None = None) -> None:
        """Images at the given steps: a video-like stream beside the signals."""
        for step, image in zip(steps, images):
            self.stream.set_time(timeline, sequence=int(step))
            if seconds_per_step is not None:
                self.stream.set_time("sim_time", duration=float(step) * seconds_per_step)
            self.stream.log(entity, rr.Image(image))
        self.stream.reset_time()

    def close(self) -> None:
        """Write the file: the default blueprint and all that was logged."""
        blueprint = None if self.blueprint is None else legend_room(self.blueprint,
                                                                     self.extents)
        write_bytes(self.path, self._encoded(blueprint))

    def _encoded(self, blueprint: rrb.Blueprint | None = None) -> bytes:
        """The buffered stream as ``.rrd`` bytes, ``blueprint`` the viewer's default,
        footer included; the stream is disconnected. rerun's own ``save`` writes them
        (a blueprint sent beside a memory sink instead left rerun 0.41's web viewer on
        its own layout, seen with ``rrd_screenshot``), into scratch space in memory
        (``/dev/shm``) where there is some, so that a full disk cannot stall it; Python
        then writes the file, and a full disk there is an OSError naming it."""
        with tempfile.TemporaryDirectory(dir=_scratch(), prefix="hmmskill-rrd-") as tmp:
            path = Path(tmp) / self.path.name
            self.stream.save(path, default_blueprint=blueprint)
            self.stream.disconnect()  # writes the footer
            return path.read_bytes()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.stream.disconnect()  # what was buffered is dropped


def series_view(origin: str, name: str, **kwargs) -> rrb.TimeSeriesView:
    """A time-series view with its legend in the top-left corner, where ``legend_room``
    makes space for it above the data (the studies' blueprints all use it)."""
    return rrb.TimeSeriesView(origin=origin, name=name,
                              plot_legend=rrb.PlotLegend(rrb.Corner2D.LeftTop), **kwargs)


def bar_view(*, origin: str, name: str, **kwargs) -> rrb.BarChartView:
    """A bar-chart view of one chart, named by its title: no legend to cover the bars."""
    return rrb.BarChartView(origin=origin, name=name, plot_legend=rrb.PlotLegend(visible=False),
                            **kwargs)


#: a legend's height per series, and the plot height it is reckoned against (pixels)
LEGEND_ROW, PLOT_HEIGHT = 20.0, 300.0
#: more series than this: no legend (it would fill the view); hovering names a curve
MAX_LEGEND_ROWS = 8


def legend_room(blueprint: rrb.Blueprint, extents: dict[str, tuple[float, float]]
                ) -> rrb.Blueprint:
    """The blueprint with each time-series view's value axis set to its data's range
    (``extents``: entity -> lowest, highest) plus room on top for a legend of one row per
    series: the legend then sits over empty space. A view with more series than
    ``MAX_LEGEND_ROWS`` shows no legend; a view that sets its own axis is left alone."""
    for view in _views(blueprint):
        if not isinstance(view, rrb.TimeSeriesView):
            continue
        summary = blueprint_views_of(view)
        shown = [e for e in extents if view_shows(summary, e, {"Scalars"})]
        if not shown or "ScalarAxis" in view.properties:
            continue
        low = min(extents[e][0] for e in shown)
        high = max(extents[e][1] for e in shown)
        span = high - low if high > low else max(abs(high), 1.0)
        if len(shown) > MAX_LEGEND_ROWS:
            view.properties["PlotLegend"] = rrb.PlotLegend(visible=False)
            top = 0.05
        else:  # the legend's share of the plot, as a share of the data's span
            share = min((len(shown) * LEGEND_ROW + 12.0) / PLOT_HEIGHT, 0.6)
            top = share / (1.0 - share)
        view.properties["ScalarAxis"] = rrb.ScalarAxis(
            range=(low - 0.05 * span, high + top * span))
    return blueprint


def _views(blueprint: rrb.Blueprint) -> list:
    """Every view of a blueprint, containers opened, in their order."""
    views, stack = [], [blueprint.root_container]
    while stack:
        item = stack.pop()
        if hasattr(item, "origin"):
            views.append(item)
        else:
            stack.extend(reversed(list(item.contents)))
    return views


def read_row_counts(path: str | os.PathLike) -> dict[str, int]:
    """Rows per entity path in a recording (for tests and checks): its time-indexed
    rows, or, for an entity logged only as static, its static rows (a series' static
    style, its colour, is not a sample)."""
    temporal: dict[str, int] = {}
    static: dict[str, int] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream().collect().stream():
        counts = static if chunk.is_static else temporal
        counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return {**static, **temporal}


#: the view kinds (``class_identifier``) that draw each archetype
_SHOWN_IN = {
    "Scalars": {"TimeSeries"}, "SeriesLines": {"TimeSeries"}, "SeriesPoints": {"TimeSeries"},
    "Image": {"2D", "3D"}, "EncodedImage": {"2D", "3D"}, "DepthImage": {"2D", "3D"},
    "Pinhole": {"2D", "3D"}, "Points2D": {"2D"}, "LineStrips2D": {"2D"}, "Boxes2D": {"2D"},
    "TextDocument": {"TextDocument"}, "TextLog": {"TextLog"}, "BarChart": {"BarChart"},
    "Tensor": {"Tensor"},
}
_SPATIAL_3D = {"Transform3D", "Boxes3D", "Ellipsoids3D", "Capsules3D", "Cylinders3D",
               "Points3D", "LineStrips3D", "Mesh3D", "Arrows3D", "Asset3D",
               "InstancePoses3D", "ViewCoordinates"}


def logged_entities(path: str | os.PathLike) -> dict[str, dict[str, set[str]]]:
    """Each entity path of a recording (without the leading ``/``), with the
    archetypes logged there and the timelines they are on (none: static)."""
    found: dict[str, dict[str, set[str]]] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream().collect().stream():
        entity = chunk.entity_path.lstrip("/")
        if entity.startswith("__"):  # the recording's own properties
            continue
        names = chunk.to_record_batch().schema.names
        info = found.setdefault(entity, {"archetypes": set(), "timelines": set()})
        info["archetypes"].update(n.split(":")[0] for n in names if ":" in n)
        info["timelines"].update(n for n in names if ":" not in n and not n.startswith("rerun."))
    return found


def blueprint_views(blueprint: rrb.Blueprint) -> list[tuple[str, str, list[str]]]:
    """(kind, origin, content rules) of every view in a blueprint, containers opened."""
    return [blueprint_views_of(view) for view in _views(blueprint)]


def blueprint_views_of(view) -> tuple[str, str, list[str]]:
    """(kind, origin, content rules) of one view."""
    contents = view.contents if view.contents is not None else ["$origin/**"]
    rules = [contents] if isinstance(contents, str) else list(contents)
    rules = [line.strip() for rule in rules for line in str(rule).splitlines()
             if line.strip()]
    return view.class_identifier, str(view.origin).strip("/"), rules


def _matches(rule: str, origin: str, entity: str) -> bool:
    pattern = rule.replace("$origin", origin).lstrip("/")
    if pattern == "**":
        return True
    if pattern.endswith("/**"):
        root = pattern[:-3]
        return root == entity or entity.startswith(root + "/")
    return pattern.rstrip("/") == entity


def view_shows(view: tuple[str, str, list[str]], entity: str, archetypes: set[str]) -> bool:
    """Whether a view (from ``blueprint_views``) includes the entity and can draw it."""
    kind, origin, rules = view
    included = False
    for rule in rules:
        if rule.startswith("-"):
            if _matches(rule[1:].strip(), origin, entity):
                included = False
        elif _matches(rule.lstrip("+").strip(), origin, entity):
            included = True
    if not included:
        return False
    for archetype in archetypes:
        kinds = {"3D"} if archetype in _SPATIAL_3D else _SHOWN_IN.get(archetype)
        if kinds is not None and kind not in kinds:
            return False
    return True


def entities_outside_views(path: str | os.PathLike, blueprint: rrb.Blueprint) -> list[str]:
    """The entities of a recording that no view of ``blueprint`` shows (for tests)."""
    views = blueprint_views(blueprint)
    return sorted(entity for entity, info in logged_entities(path).items()
                  if info["archetypes"] and not any(view_shows(v, entity, info["archetypes"])
                                                    for v in views))


def selected_timeline(blueprint: rrb.Blueprint) -> str | None:
    """The timeline a blueprint's time panel selects (None: the viewer picks)."""
    panel = getattr(blueprint, "time_panel", None)
    return None if panel is None else getattr(panel, "timeline", None)


def series_off_timeline(path: str | os.PathLike, blueprint: rrb.Blueprint) -> list[str]:
    """Time series that no time-series view can plot on the timeline the blueprint's
    time panel selects: a view plots against the viewer's timeline only, so such an
    entity would leave its view empty (for tests). All of them if none is selected."""
    timeline = selected_timeline(blueprint)
    series = {"Scalars", "SeriesLines", "SeriesPoints"}
    return sorted(entity for entity, info in logged_entities(path).items()
                  if info["archetypes"] & series and timeline not in info["timelines"])


def read_bars(path: str | os.PathLike, entity: str) -> np.ndarray:
    """The values of one static bar chart of a recording (``Recording.bars``)."""
    reader = rr.chunk.RrdReader(str(path))
    for chunk in reader.stream().filter(content="/" + entity.lstrip("/")).to_chunks():
        batch = chunk.to_record_batch()
        if "BarChart:values" in batch.schema.names:
            return np.asarray(batch.column("BarChart:values").to_pylist()[-1][0]["buffer"],
                              dtype=float)
    raise KeyError(f"{path} has no bar chart {entity!r}")


def read_series(path: str | os.PathLike, entity: str, timeline: str = "step"
                ) -> tuple[np.ndarray, np.ndarray]:
    """(times on ``timeline``, values) of one scalar series of a recording, in time order."""
    times, values = [], []
    reader = rr.chunk.RrdReader(str(path))
    for chunk in reader.stream().filter(content="/" + entity.lstrip("/")).to_chunks():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        times.append(batch.column(timeline).to_numpy())
        values.append(np.array([v[0] for v in batch.column("Scalars:scalars").to_pylist()]))
    if not times:
        raise KeyError(f"{path} has no scalar series {entity!r}")
    times, values = np.concatenate(times), np.concatenate(values)
    order = np.argsort(times, kind="stable")
    return times[order], values[order]
