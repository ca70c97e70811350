"""Scalar road geometry, compiled (numba): projection of a point onto a segment.

One implementation for both drive loops: :meth:`~.road.Road.project` calls it from
Python in the dm_control loop, and :mod:`._compiled` from compiled code. It keeps two
of Python's own algorithms, which no library offers compiled: ``math.hypot``
(CPython's correctly rounded norm, not libm's) and ``min``/``max`` (which keep the first
of equal arguments), so that distances and clamps are the ones Python computes.
"""

from __future__ import annotations

import math

import numba

_INF = math.inf
_jit = numba.njit(cache=True)


@_jit
def _max(a, b):
    """Python's ``max(a, b)``: ``a`` unless ``b`` is larger."""
    return b if b > a else a


@_jit
def _min(a, b):
    """Python's ``min(a, b)``: ``a`` unless ``b`` is smaller."""
    return b if b < a else a


@_jit
def _two_product_low(x, y):
    """The rounding error of ``x * y`` (Dekker's product; exact without overflow)."""
    z = x * y
    tx = 134217729.0 * x
    xh = tx - (tx - x)
    xl = x - xh
    ty = 134217729.0 * y
    yh = ty - (ty - y)
    yl = y - yh
    return (((xh * yh - z) + xh * yl) + xl * yh) + xl * yl


@_jit
def _py_hypot(x, y):
    """CPython 3.11's ``math.hypot(x, y)`` for finite arguments (its ``vector_norm``)."""
    ax, ay = abs(x), abs(y)
    top = ax if ax > 0.0 else 0.0
    if ay > top:
        top = ay
    if top == 0.0:
        return top
    _, max_e = math.frexp(top)
    tiny = 1.0
    if max_e < -1023:  # subnormal: scaled up first, as CPython does
        tiny = 2.2250738585072014e-308
        ax, ay = ax / tiny, ay / tiny
        _, max_e = math.frexp(top / tiny)
    scale = math.ldexp(1.0, -max_e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (ax, ay):
        v = v * scale
        hi = v * v
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += _two_product_low(v, v)
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi = -h * h
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += _two_product_low(-h, h)
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)
    return h / scale if tiny == 1.0 else tiny * (h / scale)


@_jit
def _advance(x, y, h, k, u):
    """Pose after u m along a segment of curvature k from pose (x, y, h)."""
    half = 0.5 * k * u
    chord = u if abs(half) < 1e-9 else u * math.sin(half) / half
    return x + chord * math.cos(h + half), y + chord * math.sin(h + half), h + k * u


@_jit
def _project_segment(x, y, x0, y0, h0, k, length, open_start, open_end):
    """Project (x, y) to one segment: (u along it, signed offset, distance).

    The first and last segments extend without limit past the road's ends, along the
    end tangents like `Road.point`, so a car just past an end still projects sensibly.
    """
    if k == 0.0:
        u = (x - x0) * math.cos(h0) + (y - y0) * math.sin(h0)
        u = _min(_max(u, -_INF if open_start else 0.0), _INF if open_end else length)
        fx, fy, fh = _advance(x0, y0, h0, 0.0, u)
    else:
        r = 1.0 / k
        cx, cy = x0 - r * math.sin(h0), y0 + r * math.cos(h0)
        phi0 = math.atan2(y0 - cy, x0 - cx)
        phi = math.atan2(y - cy, x - cx)
        sweep = abs(k) * length
        turn = ((phi - phi0) * math.copysign(1.0, k) - 0.5 * sweep + math.pi) % (2 * math.pi)
        u = (turn + 0.5 * sweep - math.pi) / abs(k)
        if u > length and open_end:
            ex, ey, eh = _advance(x0, y0, h0, k, length)
            extra = _max((x - ex) * math.cos(eh) + (y - ey) * math.sin(eh), 0.0)
            fx, fy, fh = _advance(ex, ey, eh, 0.0, extra)
            u = length + extra
        elif u < 0 and open_start:
            u = _min((x - x0) * math.cos(h0) + (y - y0) * math.sin(h0), 0.0)
            fx, fy, fh = _advance(x0, y0, h0, 0.0, u)
        else:
            u = _min(_max(u, 0.0), length)
            fx, fy, fh = _advance(x0, y0, h0, k, u)
    dx, dy = x - fx, y - fy
    offset = math.cos(fh) * dy - math.sin(fh) * dx
    return u, offset, _py_hypot(dx, dy)
