"""The drive loop of :func:`hmmskill.worlds.driving.drive`, compiled (numba).

A control step of the dm_control loop spends most of its time in Python: the task's
road queries and observation, the driver, the tyre model before each substep, and the
environment's bookkeeping; MuJoCo's own ``mj_step`` is a small part (the benchmark
study's ``sim/driving/*_us_per_step`` rows). This module runs the same step in
compiled code: the car's tyre model, the road geometry of ``road.py``, the task's
off-road and put-back rules of ``car.py``, the synthetic driver of ``drivers.py``, the
perturbations of ``perturb.py`` and a :class:`~hmmskill.cascade.CascadeNetwork`
driving through :class:`~.drives.ModelDriver`. MuJoCo still integrates the car:
``mj_step`` and ``mj_forward`` are called on the environment's own ``MjData``
through MuJoCo's C API, after dm_control has built and reset the episode.

Every expression repeats the Python code's floating-point operations in the same
order, with the same library functions (libm, numpy's random ``Generator`` streams,
which numba draws bit for bit, and scipy's ``j0``; the road projection is
:mod:`._geometry`'s, shared with the Python loop), so a compiled drive is bitwise the
drive of the Python loop; the tests check that over drivers, perturbations and models,
and the Python loop stays the reference (``drive(..., engine="dm_control")``).
"""

from __future__ import annotations

import glob
import math
import os

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from numba import types
from numba.core.types import ExternalFunction
from numba.extending import get_cython_function_address

from hmmskill.worlds.driving._geometry import _max, _min, _project_segment

__all__ = ["run"]

# MuJoCo's C API and scipy's j0, called by symbol name: llvmlite resolves the names
# when the kernel is linked, so numba can cache it (a ctypes pointer would stop that).
llvm.load_library_permanently(
    glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*"))[0])
llvm.add_symbol("hmmskill_j0",
                get_cython_function_address("scipy.special.cython_special", "j0"))
_mj_step = ExternalFunction("mj_step", types.void(types.intp, types.intp))
_mj_forward = ExternalFunction("mj_forward", types.void(types.intp, types.intp))
_j0 = ExternalFunction("hmmskill_j0", types.float64(types.float64))

GRAVITY = 9.81
_INF = math.inf

# Indices of the float settings (``car``, ``task``, ``driver``, ``perturb`` arrays).
(C_A, C_B, C_WHEELBASE, C_MASS, C_FRICTION, C_CORNER_F, C_CORNER_R, C_V_LOW, C_V_STOP,
 C_ROLLING, C_AIR, C_DRAG, C_STEER_LIMIT, C_PEDAL_MIN, C_PEDAL_MAX) = range(15)
(T_PREVIEW_SPACING, T_CURVATURE_SPACING, T_RESET_SPEED, T_MAX_OFFSET) = range(4)
(D_DT, D_STEER_LAG, D_PEDAL_LAG, D_FAR_TIME, D_FAR_MIN, D_NEAR_TIME, D_NEAR_MIN,
 D_NEAR_GAIN, D_WHEELBASE, D_UNDERSTEER, D_CRUISE, D_A_LAT, D_DECEL, D_SPEED_GAIN,
 D_THROTTLE, D_BRAKE, D_HYSTERESIS, D_DEAD_BAND, D_CORRECTION, D_REFRACTORY,
 D_NOISE_BASE_STEER, D_NOISE_GAIN_STEER, D_NOISE_BASE_PEDAL, D_NOISE_GAIN_PEDAL,
 D_NOISE_TIME) = range(25)
(P_DT, P_STEER_NOISE, P_PEDAL_NOISE, P_NOISE_TIME, P_SWERVE_RATE, P_SWERVE_ANGLE,
 P_SWERVE_TIME, P_STOP_RATE, P_STOP_BRAKE, P_STOP_HOLD, P_BRAKE_STOP_RATE, P_SURGE_RATE,
 P_SURGE_TIME, P_SURGE_PEDAL, P_DROP_RATE, P_DROP_TO) = range(16)
#: the columns of the ``cols`` output, in the order of DriveLog's fields
COLUMNS = ("delta", "pedal", "omega", "v_xi", "v_eta", "x", "y", "yaw", "s",
           "lateral_offset", "heading_error", "label_delta", "label_pedal")
(K_DELTA, K_PEDAL, K_OMEGA, K_V_XI, K_V_ETA, K_X, K_Y, K_YAW, K_S, K_OFFSET, K_HEADING,
 K_LABEL_DELTA, K_LABEL_PEDAL) = range(13)

_jit = numba.njit(cache=True)


# --- road geometry (road.py) ---------------------------------------------------------

@_jit
def _segment_index(seg_s, s):
    n_segments = seg_s.size - 1
    return min(max(np.searchsorted(seg_s, s, side="right") - 1, 0), n_segments - 1)


@_jit
def _locate(seg_s, curv, s):
    """``Road._locate`` for one arc length: (segment index or the end, u, curvature)."""
    n_segments = curv.size
    length = seg_s[n_segments]
    idx = _segment_index(seg_s, s)
    u = s - seg_s[idx]
    k = curv[idx]
    if s > length:
        return n_segments, s - length, 0.0
    if s < 0:
        k = 0.0
    return idx, u, k


@_jit
def _point(road, s):
    """``Road.point`` for one arc length: (x, y, heading)."""
    seg_s, curv, seg_x, seg_y, seg_h = road
    idx, u, k = _locate(seg_s, curv, s)
    x0, y0, h0 = seg_x[idx], seg_y[idx], seg_h[idx]
    h = h0 + k * u
    half = 0.5 * k * u
    chord = u if abs(half) < 1e-9 else u * math.sin(half) / half
    mid = h0 + 0.5 * k * u
    return x0 + chord * math.cos(mid), y0 + chord * math.sin(mid), h


@_jit
def _project(road, lengths, x, y, s_hint):
    """``Road.project`` with a hint: (arc length, signed lateral offset)."""
    seg_s, curv, seg_x, seg_y, seg_h = road
    n_segments = curv.size
    i = _segment_index(seg_s, s_hint)
    best_s, best_offset, best_dist = 0.0, 0.0, _INF
    first = True
    for j in range(max(0, i - 1), min(n_segments, i + 2)):
        u, offset, dist = _project_segment(x, y, seg_x[j], seg_y[j], seg_h[j], curv[j],
                                           lengths[j], j == 0, j == n_segments - 1)
        if first or dist < best_dist:
            best_s, best_offset, best_dist = seg_s[j] + u, offset, dist
            first = False
    return best_s, best_offset


@_jit
def _heading_error(road, lengths, yaw, s):
    seg_s, curv, _, _, seg_h = road
    i = _segment_index(seg_s, s)
    u = _min(_max(s - seg_s[i], 0.0), lengths[i])
    heading = seg_h[i] + curv[i] * u
    return (yaw - heading + math.pi) % (2 * math.pi) - math.pi


# --- the car (car.py) ----------------------------------------------------------------

@_jit
def _body_velocity(qpos, qvel):
    vx, vy, omega = qvel[0], qvel[1], qvel[2]
    c, s = math.cos(qpos[2]), math.sin(qpos[2])
    return c * vx + s * vy, -s * vx + c * vy, omega


@_jit
def _set_state(qpos, qvel, x, y, yaw, v_eta, v_xi, omega):
    c, s = math.cos(yaw), math.sin(yaw)
    qpos[0], qpos[1], qpos[2] = x, y, yaw
    qvel[0] = c * v_eta - s * v_xi
    qvel[1] = s * v_eta + c * v_xi
    qvel[2] = omega


@_jit
def _tyre_forces(car, qpos, qvel, command):
    """``CarPhysics.tyre_forces``: world-frame (Fx, Fy) and yaw moment."""
    yaw = qpos[2]
    vx, vy, omega = qvel[0], qvel[1], qvel[2]
    delta, pedal = command[0], command[1]
    c, s = math.cos(yaw), math.sin(yaw)
    v_eta, v_xi = c * vx + s * vy, -s * vx + c * vy
    a, b = car[C_A], car[C_B]
    v_roll = _max(abs(v_eta), car[C_V_LOW])
    steer = delta * _min(1.0, abs(v_eta) / car[C_V_LOW])
    alpha_f = steer - math.atan2(v_xi + a * omega, v_roll)
    alpha_r = -math.atan2(v_xi - b * omega, v_roll)
    load = car[C_FRICTION] * car[C_MASS] * GRAVITY / car[C_WHEELBASE]
    fmax_f, fmax_r = load * b, load * a
    fy_f = fmax_f * math.tanh(car[C_CORNER_F] * alpha_f / fmax_f)
    fy_r = fmax_r * math.tanh(car[C_CORNER_R] * alpha_r / fmax_r)
    moving = math.tanh(v_eta / car[C_V_STOP])
    drive = pedal if pedal > 0 else pedal * moving
    resist = (car[C_ROLLING] * car[C_MASS] * GRAVITY * moving
              + 0.5 * car[C_AIR] * car[C_DRAG] * v_eta * abs(v_eta))
    cs, ss = math.cos(steer), math.sin(steer)
    fx_b = drive - resist - fy_f * ss
    fy_b = fy_f * cs + fy_r
    moment = a * fy_f * cs - b * fy_r
    return c * fx_b - s * fy_b, s * fx_b + c * fy_b, moment


# --- the controllers (drivers.py, drives.ModelDriver) ---------------------------------

@_jit
def _angle_at(preview, distance):
    """``drivers._angle_at``: visual angle of the median point ``distance`` m ahead."""
    n = preview.shape[0]
    ranges = np.empty(n)
    for i in range(n):
        ranges[i] = math.hypot(preview[i, 0], preview[i, 1])  # libm's, as np.hypot
    d = _min(_max(distance, ranges[0]), ranges[n - 1])
    x = np.interp(d, ranges, preview[:, 0])
    y = np.interp(d, ranges, preview[:, 1])
    return math.atan2(y, x)


@_jit
def _noisy(p, ds, rng, command, base, gain, channel):
    """``Driver._noisy``; the OU states are ``ds[2]`` (steer) and ``ds[3]`` (pedal)."""
    tau = p[D_NOISE_TIME]
    if tau > 0:
        a = _min(1.0, p[D_DT] / tau)
        z = (1.0 - a) * ds[channel] + math.sqrt(a * (2.0 - a)) * rng.normal()
        ds[channel] = z
    else:
        z = rng.normal()
    return command + (base + gain * abs(command)) * z


# Driver state ``ds``: delta, pedal, steer noise, pedal noise, hold, from,
# since_correction, throttle (0/1), level, has_level (0/1).
(S_DELTA, S_PEDAL, S_NOISE_STEER, S_NOISE_PEDAL, S_HOLD, S_FROM, S_SINCE, S_THROTTLE,
 S_LEVEL, S_HAS_LEVEL) = range(10)


@_jit
def _driver(p, modes, ds, rng, v_seen, preview, distance, curvature):
    """``Driver.__call__`` on the observation it acts on (``reaction_delay`` s old)."""
    v = _max(v_seen, 1.0)
    d_far = _max(p[D_FAR_MIN], p[D_FAR_TIME] * v)
    d_near = _max(p[D_NEAR_MIN], p[D_NEAR_TIME] * v)
    target = (2.0 * (p[D_WHEELBASE] + p[D_UNDERSTEER] * v * v) / d_far
              * _angle_at(preview, d_far) + p[D_NEAR_GAIN] * _angle_at(preview, d_near))
    dt = p[D_DT]
    # Driver._steer
    if modes[0] == 0:
        steer_cmd = _noisy(p, ds, rng, target, p[D_NOISE_BASE_STEER],
                           p[D_NOISE_GAIN_STEER], S_NOISE_STEER)
    else:
        ds[S_SINCE] += dt
        if ds[S_SINCE] < p[D_CORRECTION]:
            frac = ds[S_SINCE] / p[D_CORRECTION]
            steer_cmd = ds[S_FROM] + frac * (ds[S_HOLD] - ds[S_FROM])
        elif ds[S_SINCE] >= p[D_REFRACTORY] and abs(target - ds[S_HOLD]) > p[D_DEAD_BAND]:
            ds[S_FROM] = ds[S_HOLD]
            step = target - ds[S_HOLD]
            ds[S_HOLD] = ds[S_HOLD] + _noisy(p, ds, rng, step, p[D_NOISE_BASE_STEER],
                                             p[D_NOISE_GAIN_STEER], S_NOISE_STEER)
            ds[S_SINCE] = 0.0
            steer_cmd = ds[S_FROM]
        else:
            steer_cmd = ds[S_HOLD]
    # Driver._target_speed
    v_allowed_min = _INF
    for i in range(distance.size):
        k = max(abs(curvature[i]), 1e-6)  # np.maximum
        v_curve = math.sqrt(p[D_A_LAT] / k)
        v_allowed = math.sqrt(v_curve * v_curve + 2.0 * p[D_DECEL] * distance[i])
        if v_allowed < v_allowed_min or i == 0:
            v_allowed_min = v_allowed
    v_target = _min(p[D_CRUISE], v_allowed_min)
    # Driver._pedal_target
    error = v_target - v
    if modes[1] == 0:
        wanted = _min(_max(p[D_SPEED_GAIN] * error, -p[D_BRAKE]), p[D_THROTTLE])
        pedal_cmd = _noisy(p, ds, rng, wanted, p[D_NOISE_BASE_PEDAL], p[D_NOISE_GAIN_PEDAL],
                           S_NOISE_PEDAL)
    else:
        throttle = ds[S_THROTTLE] != 0.0
        switch = (throttle and error < -p[D_HYSTERESIS]) or (
            not throttle and error > p[D_HYSTERESIS])
        if switch or ds[S_HAS_LEVEL] == 0.0:
            throttle = error >= 0 if ds[S_HAS_LEVEL] == 0.0 else not throttle
            ds[S_THROTTLE] = 1.0 if throttle else 0.0
            level = p[D_THROTTLE] if throttle else -p[D_BRAKE]
            ds[S_LEVEL] = _noisy(p, ds, rng, level, p[D_NOISE_BASE_PEDAL],
                                 p[D_NOISE_GAIN_PEDAL], S_NOISE_PEDAL)
            ds[S_HAS_LEVEL] = 1.0
        pedal_cmd = ds[S_LEVEL]
    # Driver._lag
    tau = p[D_STEER_LAG]
    if tau > 0:
        ds[S_DELTA] = ds[S_DELTA] + _min(1.0, dt / tau) * (steer_cmd - ds[S_DELTA])
    else:
        ds[S_DELTA] = steer_cmd
    tau = p[D_PEDAL_LAG]
    if tau > 0:
        ds[S_PEDAL] = ds[S_PEDAL] + _min(1.0, dt / tau) * (pedal_cmd - ds[S_PEDAL])
    else:
        ds[S_PEDAL] = pedal_cmd
    return ds[S_DELTA], ds[S_PEDAL]


@_jit
def _activate(code, a):
    """A unit's activation, as ``cascade.ACTIVATIONS[name].scalar`` computes it."""
    if code == 0:
        if a >= 0.0:
            return 1.0 / (1.0 + math.exp(-a))
        e = math.exp(a)
        return e / (1.0 + e)
    if code == 1:
        return math.tanh(a)
    if code == 2:
        return math.exp(-a * a)
    if code == 3:
        return math.sin(a)
    if code == 4:
        return math.cos(a)
    return _j0(a)


@_jit
def _network(net_x, net_bias, codes, w_hidden, w_out, x, h):
    """``CascadeNetwork.predict_one`` on ``x``: (delta, pedal), its sums added in the
    same order (``cascade._dot_in_order``)."""
    base = net_x @ x + net_bias
    n_units = codes.size
    for j in range(n_units):
        acc = 0.0
        for i in range(j):
            acc += w_hidden[j, i] * h[i]
        h[j] = _activate(codes[j], base[j] + acc)
    out = np.empty(2)
    for o in range(2):
        acc = 0.0
        for i in range(n_units):
            acc += w_out[o, i] * h[i]
        out[o] = base[n_units + o] + acc
    return out[0], out[1]


# --- perturbations (perturb.py) ------------------------------------------------------

# Perturber state ``ps``: noise (2), swerve_left, swerve_delta, stop, stop_brake,
# surge_left, factor.
(Q_NOISE0, Q_NOISE1, Q_SWERVE_LEFT, Q_SWERVE_DELTA, Q_STOP, Q_STOP_BRAKE, Q_SURGE_LEFT,
 Q_FACTOR) = range(8)


@_jit
def _event(rng, rate, dt):
    return rate > 0 and rng.random() < rate * dt / 60.0


@_jit
def _perturb(q, ps, rng, delta, pedal):
    """``Perturber.__call__``: the executed command; sets the step's speed factor."""
    dt = q[P_DT]
    braking = pedal < 0
    a = _min(1.0, dt / q[P_NOISE_TIME])
    root = math.sqrt(a * (2 - a))
    z0 = rng.normal()
    z1 = rng.normal()
    ps[Q_NOISE0] = (1 - a) * ps[Q_NOISE0] + root * z0
    ps[Q_NOISE1] = (1 - a) * ps[Q_NOISE1] + root * z1
    delta += q[P_STEER_NOISE] * ps[Q_NOISE0]
    pedal += q[P_PEDAL_NOISE] * ps[Q_NOISE1]
    if ps[Q_SWERVE_LEFT] <= 0 and _event(rng, q[P_SWERVE_RATE], dt):
        ps[Q_SWERVE_LEFT] = q[P_SWERVE_TIME]
        ps[Q_SWERVE_DELTA] = rng.uniform(-q[P_SWERVE_ANGLE], q[P_SWERVE_ANGLE])
    if ps[Q_SWERVE_LEFT] > 0:
        ps[Q_SWERVE_LEFT] -= dt
        delta = ps[Q_SWERVE_DELTA]
    if ps[Q_SURGE_LEFT] <= 0 and _event(rng, q[P_SURGE_RATE], dt):
        ps[Q_SURGE_LEFT] = max(1.0, np.round(q[P_SURGE_TIME] / dt))  # round half even
    if ps[Q_SURGE_LEFT] > 0:
        ps[Q_SURGE_LEFT] -= 1.0
        pedal = q[P_SURGE_PEDAL]
    ps[Q_FACTOR] = 1.0
    if ps[Q_STOP] <= 0 and (_event(rng, q[P_STOP_RATE], dt)
                            or (braking and _event(rng, q[P_BRAKE_STOP_RATE], dt))):
        ps[Q_STOP] = q[P_STOP_HOLD]
        ps[Q_STOP_BRAKE] = rng.uniform(0.0, q[P_STOP_BRAKE])
        ps[Q_FACTOR] = 0.0
    elif _event(rng, q[P_DROP_RATE], dt):
        ps[Q_FACTOR] = rng.uniform(0.0, q[P_DROP_TO])
    if ps[Q_STOP] > 0:
        ps[Q_STOP] -= dt
        pedal = -ps[Q_STOP_BRAKE]
    return delta, pedal


# --- the loop (drives.drive, DrivingTask, control.Environment.step) -------------------

@_jit
def _observe(road, task, qpos, ts, preview, curvature, distance, k):
    """The task's observation into row ``k``: preview, curvature ahead; (v_eta, v_xi,
    omega, heading error)."""
    x, y, yaw = qpos[0], qpos[1], qpos[2]
    c, si = math.cos(yaw), math.sin(yaw)
    spacing = task[T_PREVIEW_SPACING]
    for i in range(preview.shape[1]):
        px, py, _ = _point(road, ts[0] + spacing * (i + 1))
        dx, dy = px - x, py - y
        preview[k, i, 0] = c * dx + si * dy
        preview[k, i, 1] = -si * dx + c * dy
    seg_s, curv = road[0], road[1]
    for i in range(distance.size):
        curvature[k, i] = _locate(seg_s, curv, ts[0] + distance[i])[2]


@_jit
def _update_road_state(road, lengths, task, qpos, ts, counts):
    """``DrivingTask._update_road_state``; ``ts``: s, offset, off_road, left_road."""
    ts[0], ts[1] = _project(road, lengths, qpos[0], qpos[1], ts[0])
    off = abs(ts[1]) > task[T_MAX_OFFSET]
    if off and ts[2] == 0.0:
        counts[0] += 1
    ts[2] = 1.0 if off else 0.0


@numba.njit(cache=True, nogil=True)  # drives on several threads run at once
def run(model_ptr, data_ptr, qpos, qvel, qfrc, command, road, lengths, car, n_sub_steps,
        task, reset_off_road, distance, ts, counts, kind, driver, modes, delay, driver_rng,
        net_x, net_bias, codes, w_hidden, w_out, n_prev_states, n_prev_commands,
        perturb, perturber_rng, cols, preview, off_road, curvature, observed, ds, ps, loop,
        start, stop):
    """Drive control steps ``start`` to ``stop`` (of ``cols.shape[1]``); returns whether
    the road ended (the last row then is ``loop[2] - 1``).

    ``kind`` 0 drives with the synthetic driver (``driver`` its settings, ``modes`` its
    steering and pedal modes, ``delay`` its reaction delay in steps), 1 with a cascade
    network (``net_*``, ``codes``, ``w_*``: its fast path). ``perturb`` is empty for
    an unperturbed drive. ``ts`` holds the task's (s, offset, off_road, left_road),
    ``counts`` its (off-road events, resets); ``curvature`` and ``observed`` each row's
    curvature ahead and observed command; ``ds`` the driver's state, ``ps`` the
    perturber's, ``loop`` (history start, resets seen, rows done): all carried from one
    call to the next (:func:`new_state`).
    """
    road_length = road[0][road[0].size - 1]
    perturbed = perturb.size > 0
    hidden = np.empty(codes.size)
    n_features = 3 * (n_prev_states + 1) + 2 * n_prev_commands + 2 * preview.shape[1]
    features = np.empty(n_features)
    history_start, resets_seen = loop[0], loop[1]
    for k in range(start, stop):
        v_eta, v_xi, omega = _body_velocity(qpos, qvel)
        cols[K_V_ETA, k], cols[K_V_XI, k], cols[K_OMEGA, k] = v_eta, v_xi, omega
        cols[K_X, k], cols[K_Y, k], cols[K_YAW, k] = qpos[0], qpos[1], qpos[2]
        cols[K_S, k] = ts[0]
        cols[K_OFFSET, k] = ts[1]
        cols[K_HEADING, k] = _heading_error(road, lengths, qpos[2], ts[0])
        off_road[k] = ts[3] != 0.0
        observed[k, 0], observed[k, 1] = command[0], command[1]
        _observe(road, task, qpos, ts, preview, curvature, distance, k)
        if counts[1] > resets_seen:
            resets_seen = counts[1]
            history_start = k  # ModelDriver.on_put_back
        if kind == 0:
            seen = max(0, k - delay)
            delta, pedal = _driver(driver, modes, ds, driver_rng, cols[K_V_ETA, seen],
                                   preview[seen], distance, curvature[seen])
        else:
            j = 0
            for lag in range(n_prev_states + 1):
                row = max(k - lag, history_start)
                features[j] = cols[K_V_XI, row]
                features[j + 1] = cols[K_V_ETA, row]
                features[j + 2] = cols[K_OMEGA, row]
                j += 3
            for lag in range(n_prev_commands):
                row = max(k - lag, history_start)
                features[j], features[j + 1] = observed[row, 0], observed[row, 1]
                j += 2
            for i in range(preview.shape[1]):
                features[j], features[j + 1] = preview[k, i, 0], preview[k, i, 1]
                j += 2
            delta, pedal = _network(net_x, net_bias, codes, w_hidden, w_out, features,
                                    hidden)
        label_delta, label_pedal = delta, pedal
        if perturbed:
            delta, pedal = _perturb(perturb, ps, perturber_rng, delta, pedal)
            factor = ps[Q_FACTOR]
            if factor != 1.0:
                v_eta, v_xi, omega = _body_velocity(qpos, qvel)
                _set_state(qpos, qvel, qpos[0], qpos[1], qpos[2], factor * v_eta,
                           factor * v_xi, factor * omega)
                _mj_forward(model_ptr, data_ptr)
        # DrivingTask.before_step, CarPhysics.step, DrivingTask.after_step
        command[0] = _min(_max(delta, -car[C_STEER_LIMIT]), car[C_STEER_LIMIT])
        command[1] = _min(_max(pedal, car[C_PEDAL_MIN]), car[C_PEDAL_MAX])
        for _ in range(n_sub_steps):
            qfrc[0], qfrc[1], qfrc[2] = _tyre_forces(car, qpos, qvel, command)
            _mj_step(model_ptr, data_ptr)
        _update_road_state(road, lengths, task, qpos, ts, counts)
        ts[3] = ts[2]
        if ts[2] != 0.0 and reset_off_road:
            x, y, h = _point(road, ts[0])
            speed = _min(_body_velocity(qpos, qvel)[0], task[T_RESET_SPEED])
            _set_state(qpos, qvel, x, y, h, _max(speed, 0.0), 0.0, 0.0)
            _mj_forward(model_ptr, data_ptr)
            _mj_forward(model_ptr, data_ptr)
            counts[1] += 1
            _update_road_state(road, lengths, task, qpos, ts, counts)
        cols[K_DELTA, k], cols[K_PEDAL, k] = command[0], command[1]
        cols[K_LABEL_DELTA, k] = _min(_max(label_delta, -car[C_STEER_LIMIT]),
                                      car[C_STEER_LIMIT])
        cols[K_LABEL_PEDAL, k] = _min(_max(label_pedal, car[C_PEDAL_MIN]), car[C_PEDAL_MAX])
        loop[2] = k + 1
        if ts[0] >= road_length:
            loop[0], loop[1] = history_start, resets_seen
            return True
    loop[0], loop[1] = history_start, resets_seen
    return False


def new_state(n_steps: int, n_curvature: int):
    """The scratch arrays ``run`` carries from call to call, for a drive of ``n_steps``:
    curvature, observed, ds, ps, loop."""
    ds = np.zeros(10)
    ds[S_SINCE] = _INF
    ds[S_THROTTLE] = 1.0
    return (np.empty((n_steps, n_curvature)), np.empty((n_steps, 2)), ds, np.zeros(8),
            np.zeros(3, dtype=np.int64))


# --- settings as arrays (the Python side) ---------------------------------------------

def car_settings(car) -> np.ndarray:
    """A :class:`~.car.CarSpec` as the kernel's ``car`` array."""
    return np.array([car.cg_to_front, car.cg_to_rear, car.wheelbase, car.mass, car.friction,
                     car.cornering_front, car.cornering_rear, car.v_low, car.v_stop,
                     car.rolling_resistance, car.air_density, car.drag_area,
                     car.steer_limit, car.pedal_min, car.pedal_max], dtype=float)


def task_settings(task, max_offset: float) -> np.ndarray:
    """A :class:`~.car.TaskSpec` (and the task's off-road offset) as the ``task`` array."""
    return np.array([task.preview_spacing, task.curvature_spacing, task.reset_speed,
                     max_offset], dtype=float)


def driver_settings(params, dt: float) -> tuple[np.ndarray, np.ndarray, int]:
    """A :class:`~.drivers.DriverParams`: the ``driver`` array, ``modes`` and ``delay``."""
    values = np.array([dt, params.steer_lag, params.pedal_lag, params.far_time,
                       params.far_min, params.near_time, params.near_min, params.near_gain,
                       params.wheelbase, params.understeer, params.cruise_speed,
                       params.a_lat_max, params.decel_plan, params.speed_gain,
                       params.throttle_max, params.brake_max, params.speed_hysteresis,
                       params.dead_band, params.correction_time, params.refractory,
                       params.noise_base_steer, params.noise_gain_steer,
                       params.noise_base_pedal, params.noise_gain_pedal, params.noise_time],
                      dtype=float)
    modes = np.array([params.steering_mode == "intermittent",
                      params.pedal_mode == "bang_bang"], dtype=np.int64)
    return values, modes, int(round(params.reaction_delay / dt))


def perturbation_settings(spec, dt: float) -> np.ndarray:
    """A :class:`~.perturb.Perturbation` as the ``perturb`` array (empty: none)."""
    if spec is None or not spec.active:
        return np.empty(0)
    return np.array([dt, spec.steer_noise, spec.pedal_noise, spec.noise_time,
                     spec.swerve_rate, spec.swerve_angle, spec.swerve_time, spec.stop_rate,
                     spec.stop_brake, spec.stop_hold, spec.brake_stop_rate, spec.surge_rate,
                     spec.surge_time, spec.surge_pedal, spec.drop_rate, spec.drop_to],
                    dtype=float)
