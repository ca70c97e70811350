"""The road of paper 000's driving simulator: straight segments and circular arcs.

A road is a chain of constant-curvature segments (curvature 0 for a straight, +1/R for
an arc turning left, -1/R for one turning right), each starting where and with the
heading at which the previous one ends, so position and heading are continuous by
construction. Arc length `s` runs from 0 at the start; the lateral offset of a point is
signed, positive to the left of the median. Past either end the road continues as a
straight line along the end tangent, so previews never run out.

Random roads keep every heading within `RoadSpec.max_heading` of the +x axis. The road
is then the graph of a function of x, which cannot cross itself, so projecting a point
to the nearest stretch of road is never ambiguous.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from hmmskill.worlds.driving._geometry import _advance, _project_segment


@dataclass(frozen=True)
class RoadSpec:
    """Ranges for a random road (lengths in m, angles in rad).

    A road of `length` is built from the straight `start_length`, then segments that
    are arcs with probability `p_arc` (turning left or right with equal odds, radius
    and sweep uniform in their ranges) and straights otherwise (length uniform).
    `lane_width` is the drivable width, centred on the median.
    """

    length: float = 20000.0
    lane_width: float = 6.0
    start_length: float = 60.0
    straight_length: tuple[float, float] = (30.0, 250.0)
    arc_radius: tuple[float, float] = (40.0, 300.0)
    arc_sweep: tuple[float, float] = (0.3, 1.8)
    p_arc: float = 0.6
    max_heading: float = 1.3

    def __post_init__(self):
        for name in ("length", "lane_width", "start_length"):
            if not getattr(self, name) > 0:
                raise ValueError(f"RoadSpec.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("straight_length", "arc_radius", "arc_sweep"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(
                    f"RoadSpec.{name} must be a range 0 < min <= max, got {getattr(self, name)!r}")
        if not 0 <= self.p_arc <= 1:
            raise ValueError(f"RoadSpec.p_arc must be in [0, 1], got {self.p_arc!r}")
        if not 0 < self.max_heading < math.pi / 2:
            raise ValueError(f"RoadSpec.max_heading must be in (0, pi/2), got {self.max_heading!r}")
        if self.arc_sweep[0] > 2 * self.max_heading:
            raise ValueError(
                f"RoadSpec.arc_sweep minimum {self.arc_sweep[0]!r} cannot fit within "
                f"+-max_heading={self.max_heading!r}")


class Road:
    """A continuous chain of straight and circular segments with a lane width.

    Build one with `Road.from_segments` (hand-made) or `Road.random` (seeded).
    Segment i has signed curvature `curvatures[i]` and length `lengths[i]` and starts
    at arc length `segment_s[i]`, position (`segment_x[i]`, `segment_y[i]`) and heading
    `segment_heading[i]`; index n_segments of those arrays is the road's end.
    """

    def __init__(self, curvatures, lengths, lane_width, start=(0.0, 0.0, 0.0)):
        k = np.asarray(curvatures, dtype=float)
        ell = np.asarray(lengths, dtype=float)
        if k.ndim != 1 or k.shape != ell.shape or k.size == 0:
            raise ValueError("curvatures and lengths must be equal-length, non-empty 1-D sequences")
        if np.any(ell <= 0):
            raise ValueError(f"segment lengths must be > 0, got {ell[ell <= 0]!r}")
        if not lane_width > 0:
            raise ValueError(f"lane_width must be > 0, got {lane_width!r}")
        self.lane_width = float(lane_width)
        self.curvatures = k
        self.lengths = ell
        n = k.size
        self.segment_s = np.concatenate([[0.0], np.cumsum(ell)])
        self._starts = self.segment_s.tolist()  # for bisect, much faster than numpy per call
        self.segment_x = np.empty(n + 1)
        self.segment_y = np.empty(n + 1)
        self.segment_heading = np.empty(n + 1)
        self.segment_x[0], self.segment_y[0], self.segment_heading[0] = start
        for i in range(n):
            x, y, h = _advance(self.segment_x[i], self.segment_y[i], self.segment_heading[i], k[i], ell[i])
            self.segment_x[i + 1], self.segment_y[i + 1], self.segment_heading[i + 1] = x, y, h

    @property
    def length(self) -> float:
        """Total arc length of the road (m)."""
        return float(self.segment_s[-1])

    @property
    def n_segments(self) -> int:
        return int(self.curvatures.size)

    @classmethod
    def from_segments(cls, segments, lane_width, start=(0.0, 0.0, 0.0)) -> "Road":
        """A road from `("straight", length)` and `("arc", signed_radius, sweep)` items.

        A positive radius turns left, a negative one right; sweep is in rad (> 0).
        """
        curvatures, lengths = [], []
        for seg in segments:
            if seg[0] == "straight":
                curvatures.append(0.0)
                lengths.append(float(seg[1]))
            elif seg[0] == "arc":
                radius, sweep = float(seg[1]), float(seg[2])
                if radius == 0 or sweep <= 0:
                    raise ValueError(f"arc needs a non-zero radius and a positive sweep, got {seg!r}")
                curvatures.append(1.0 / radius)
                lengths.append(abs(radius) * sweep)
            else:
                raise ValueError(f"unknown segment kind {seg[0]!r}; use 'straight' or 'arc'")
        return cls(curvatures, lengths, lane_width, start)

    @classmethod
    def random(cls, spec: RoadSpec, seed) -> "Road":
        """A seeded random road following `spec` (same seed, same road)."""
        rng = np.random.default_rng(seed)
        curvatures, lengths = [0.0], [spec.start_length]
        heading, total = 0.0, spec.start_length
        while total < spec.length:
            if rng.random() < spec.p_arc:
                radius = rng.uniform(*spec.arc_radius)
                sweep = rng.uniform(*spec.arc_sweep)
                direction = 1.0 if rng.random() < 0.5 else -1.0
                # Turn the other way, or turn less, rather than leave the heading band.
                if abs(heading + direction * sweep) > spec.max_heading:
                    direction = -direction
                sweep = min(sweep, spec.max_heading - direction * heading)
                if sweep <= 0.05:
                    continue
                curvatures.append(direction / radius)
                lengths.append(radius * sweep)
                heading += direction * sweep
            else:
                curvatures.append(0.0)
                lengths.append(rng.uniform(*spec.straight_length))
            total += lengths[-1]
        return cls(curvatures, lengths, spec.lane_width)

    # --- geometry along the median -------------------------------------------------

    def _locate(self, s):
        s = np.asarray(s, dtype=float)
        idx = np.clip(np.searchsorted(self.segment_s, s, side="right") - 1, 0, self.n_segments - 1)
        u = s - self.segment_s[idx]
        k = self.curvatures[idx]
        # Beyond either end the road goes on straight along the end tangent.
        before, after = s < 0, s > self.length
        idx_end = np.where(after, self.n_segments, idx)
        u = np.where(after, s - self.length, u)
        k = np.where(before | after, 0.0, k)
        return idx_end, u, k

    def point(self, s):
        """Median position and heading at arc length(s) s: arrays (x, y, heading)."""
        idx, u, k = self._locate(s)
        x0, y0, h0 = self.segment_x[idx], self.segment_y[idx], self.segment_heading[idx]
        h = h0 + k * u
        # sin(h0 + k u) - sin(h0) over k, written to stay exact as k -> 0.
        chord = _sinc_len(k, u)
        mid = h0 + 0.5 * k * u
        return x0 + chord * np.cos(mid), y0 + chord * np.sin(mid), h

    def curvature(self, s):
        """Signed curvature (1/m, positive turning left) at arc length(s) s."""
        return self._locate(s)[2]

    def polyline(self, ds: float = 1.0, s_start: float = 0.0, s_end: float | None = None):
        """The median sampled every `ds` m from s_start to s_end: an (m, 2) array."""
        s_end = self.length if s_end is None else s_end
        s = np.append(np.arange(s_start, s_end, ds), s_end)
        x, y, _ = self.point(s)
        return np.stack([x, y], axis=1)

    def edges(self, ds: float = 1.0, s_start: float = 0.0, s_end: float | None = None):
        """Left and right lane edges sampled like `polyline`: two (m, 2) arrays."""
        s_end = self.length if s_end is None else s_end
        s = np.append(np.arange(s_start, s_end, ds), s_end)
        x, y, h = self.point(s)
        half = 0.5 * self.lane_width
        nx, ny = -np.sin(h), np.cos(h)
        left = np.stack([x + half * nx, y + half * ny], axis=1)
        right = np.stack([x - half * nx, y - half * ny], axis=1)
        return left, right

    # --- relations between a car and the road --------------------------------------

    def project(self, x: float, y: float, s_hint: float | None = None):
        """Nearest median point to (x, y): (arc length s, signed lateral offset).

        With `s_hint` (the last known s) only the segments around it are searched,
        which keeps this cheap enough to call every control step.
        """
        if s_hint is None:
            candidates = range(self.n_segments)
        else:
            i = self._segment_index(s_hint)
            candidates = range(max(0, i - 1), min(self.n_segments, i + 2))
        best = None
        for i in candidates:
            u, offset, dist = _project_segment(
                x, y, self.segment_x[i], self.segment_y[i], self.segment_heading[i],
                self.curvatures[i], self.lengths[i],
                open_start=(i == 0), open_end=(i == self.n_segments - 1))
            if best is None or dist < best[2]:
                best = (self.segment_s[i] + u, offset, dist)
        return best[0], best[1]

    def heading_error(self, yaw: float, s: float) -> float:
        """Car yaw minus road heading at s, wrapped to [-pi, pi)."""
        i = self._segment_index(s)
        u = min(max(s - self.segment_s[i], 0.0), self.lengths[i])
        heading = self.segment_heading[i] + self.curvatures[i] * u
        return (yaw - heading + math.pi) % (2 * math.pi) - math.pi

    def _segment_index(self, s: float) -> int:
        """Index of the segment holding arc length s (the first or last past the ends)."""
        return min(max(bisect.bisect_right(self._starts, s) - 1, 0), self.n_segments - 1)

    def preview(self, x, y, yaw, s, n_points: int = 15, spacing: float = 5.0):
        """Body-frame (forward, left) coordinates of median points ahead: (n_points, 2).

        The points lie at arc lengths s + spacing, ..., s + n_points * spacing: the
        discretised view of the road that paper 000 feeds its models.
        """
        px, py, _ = self.point(s + spacing * np.arange(1, n_points + 1))
        dx, dy = px - x, py - y
        c, si = math.cos(yaw), math.sin(yaw)
        return np.stack([c * dx + si * dy, -si * dx + c * dy], axis=1)

    def curvature_ahead(self, s, n_points: int = 20, spacing: float = 10.0):
        """(distance ahead, curvature) at s, s + spacing, ...: (n_points, 2), the curves coming."""
        distance = spacing * np.arange(n_points)
        return np.stack([distance, self.curvature(s + distance)], axis=1)


def _sinc_len(k, u):
    """Chord length of an arc of curvature k and length u (u for a straight)."""
    half = 0.5 * k * u
    safe = np.where(np.abs(half) < 1e-9, 1.0, half)
    return np.where(np.abs(half) < 1e-9, u, u * np.sin(safe) / safe)
