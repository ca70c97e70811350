"""Example trajectory files for the own-data studies, from processes whose truth is known.

``SegmentHMM``: a known HMM whose hidden states each emit one continuous segment (per
dimension a sinusoid of a state-specific frequency and amplitude, phase-continuous,
plus noise), so that the encoder's windows recover symbol-like structure. Two styles
(``EXPERT``, ``OTHER``) and their blend stand for human demonstrations, a policy that
learned them imperfectly, and a different way of doing the task.

``operation``: one ORU exchange along Z (paper 001): minimum-jerk sub-movements down,
grasp, unscrew (the hex driver's vibration), up. A sluggish operation moves slower in
several hesitant sub-movements with pauses between, and sometimes starts a short
movement the wrong way and corrects it.

``python -m hmmskill.examples OUT_DIR`` writes the files the README's example uses:
``demos/``, ``rollouts/``, ``other/`` (CSV at 50 Hz: time, steer, pedal),
``operations/`` (CSV at 40 Hz: time, x, y, z), ``labels.csv`` (trajectory, label), and
``reaches/`` (the reach case, ``REACH_CASE``: 2-D reaches at 50 Hz, demos and seven
comparison sets whose truth is known).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .io.atomic import atomic_path
from .io.trajectories import save_trajectory
from .worlds.reaches import ReachGenerator

DEMO_RATE = 50.0  # Hz, paper 000's driving simulator
OPERATION_RATE = 40.0  # Hz, paper 001's SM^2 recordings
DEMO_COLUMNS = ("steer", "pedal")
OPERATION_COLUMNS = ("x", "y", "z")


@dataclass(frozen=True, eq=False)
class SegmentHMM:
    """A Markov chain over N states; state i emits ``segment`` samples per dimension j:
    ``amplitudes[i, j] * sin(phase)``, the phase advancing ``frequencies[i, j]`` cycles
    per segment, plus Gaussian noise of standard deviation ``noise``."""

    startprob: np.ndarray  # (N,)
    transmat: np.ndarray  # (N, N), rows sum to one
    frequencies: np.ndarray  # (N, d) cycles per segment
    amplitudes: np.ndarray  # (N, d)
    segment: int = 16
    noise: float = 0.05

    def __post_init__(self):
        n = len(self.startprob)
        if self.transmat.shape != (n, n) or not np.allclose(self.transmat.sum(1), 1):
            raise ValueError(f"transmat must be ({n}, {n}) with rows summing to one")
        if self.frequencies.shape != self.amplitudes.shape or len(self.frequencies) != n:
            raise ValueError("frequencies and amplitudes must both be (N, d)")
        if self.segment < 2 or self.noise < 0:
            raise ValueError(f"segment must be >= 2 and noise >= 0, got {self.segment}, "
                             f"{self.noise}")

    def sample_states(self, n_segments: int, rng: np.random.Generator) -> np.ndarray:
        u = rng.random(n_segments)
        cum_start, cum_trans = np.cumsum(self.startprob), np.cumsum(self.transmat, axis=1)
        last = len(self.startprob) - 1
        states = np.empty(n_segments, dtype=np.int64)
        states[0] = min(np.searchsorted(cum_start, u[0], "right"), last)
        for t in range(1, n_segments):  # a Markov chain: each step needs the previous
            states[t] = min(np.searchsorted(cum_trans[states[t - 1]], u[t], "right"), last)
        return states

    def sample(self, n_segments: int, rng: np.random.Generator):
        """(signal (n_segments * segment, d), hidden states (n_segments,))."""
        states = self.sample_states(n_segments, rng)
        per_sample = np.repeat(states, self.segment)
        step = 2 * np.pi * self.frequencies[per_sample] / self.segment
        phase = rng.uniform(0, 2 * np.pi, self.frequencies.shape[1]) + np.cumsum(step, 0)
        signal = self.amplitudes[per_sample] * np.sin(phase)
        return signal + self.noise * rng.standard_normal(signal.shape), states


def _cycle(stay, forward: int) -> np.ndarray:
    """Stay with probability ``stay[i]``, else mostly move ``forward`` states on."""
    n = len(stay)
    A = np.zeros((n, n))
    for i, p in enumerate(stay):
        A[i] = (1 - p) * 0.1 / (n - 2)
        A[i, i] = p
        A[i, (i + forward) % n] = (1 - p) * 0.9
    return A / A.sum(axis=1, keepdims=True)


_FREQUENCIES = np.array([[1.0, 0.5], [2.0, 1.0], [3.0, 2.0], [5.0, 3.0]])
_AMPLITUDES = np.array([[1.0, 0.3], [0.6, 0.8], [0.9, 0.5], [0.3, 1.0]])
_UNIFORM = np.full(4, 0.25)

#: the demonstrator: runs through the four primitives in order, briskly
EXPERT = SegmentHMM(_UNIFORM, _cycle([0.6, 0.6, 0.6, 0.6], +1), _FREQUENCIES, _AMPLITUDES)
#: another style: the last two primitives faster and stronger, and the primitives
#: switched quickly, mostly between non-neighbours (0 <-> 2, 1 <-> 3)
OTHER = SegmentHMM(_UNIFORM, _cycle([0.3, 0.3, 0.3, 0.3], +2),
                   np.array([[1.0, 0.5], [2.0, 1.0], [4.0, 3.0], [6.0, 5.0]]),
                   np.array([[1.0, 0.3], [0.6, 0.8], [1.2, 0.9], [0.8, 1.3]]))


def blend(a: SegmentHMM, b: SegmentHMM, weight: float) -> SegmentHMM:
    """``(1 - weight)`` of ``a`` and ``weight`` of ``b``: transitions, frequencies and
    amplitudes interpolated (a policy part way between two styles)."""
    if not 0 <= weight <= 1:
        raise ValueError(f"weight must be in [0, 1], got {weight!r}")

    def mix(x, y):
        return (1 - weight) * x + weight * y

    return SegmentHMM(mix(a.startprob, b.startprob), mix(a.transmat, b.transmat),
                      mix(a.frequencies, b.frequencies), mix(a.amplitudes, b.amplitudes),
                      a.segment, mix(a.noise, b.noise))


# --- ORU exchange operations (paper 001) ----------------------------------------------


def _minimum_jerk(n: int) -> np.ndarray:
    tau = np.linspace(0, 1, n)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def _movement(dz: float, seconds: float, pauses: list[float], rng, rate: float,
              sub_movements: int = 1):
    """Z samples of a move by ``dz`` in ``sub_movements`` pieces, a pause after each but
    the last (``pauses``), each piece a minimum-jerk profile (bell-shaped speed)."""
    shares = rng.dirichlet(np.full(sub_movements, 4.0))
    pieces, z = [], 0.0
    for k, share in enumerate(shares):
        n = max(int(round(seconds * share * rate)), 2)
        pieces.append(z + dz * share * _minimum_jerk(n))
        z += dz * share
        if k < sub_movements - 1:
            pieces.append(np.full(int(round(pauses[k] * rate)), z))
    return np.concatenate(pieces)


def operation(rng: np.random.Generator, sluggish: bool, rate: float = OPERATION_RATE,
              noise: float = 5e-4):
    """One ORU exchange: (time (t,), xyz (t, 3)) in seconds and metres.

    Smooth: down 0.3 m in about 1.8 s, grasp, unscrew about 2 s, up. Sluggish: each
    move about 1.8 times slower, in 2-3 sub-movements with 0.4-1.2 s pauses between,
    and with probability one half a 2-4 cm movement the wrong way first.
    """
    slow = rng.uniform(1.6, 2.0) if sluggish else rng.uniform(0.9, 1.1)
    parts = [np.full(int(rate * rng.uniform(0.2, 0.4)), 0.0)]

    def move(dz):
        n_sub = int(rng.integers(2, 4)) if sluggish else 1
        pauses = list(rng.uniform(0.4, 1.2, n_sub))
        if sluggish and rng.random() < 0.5:  # a mistaken command, then the correction
            wrong = -np.sign(dz) * rng.uniform(0.02, 0.04)
            parts.append(parts[-1][-1] + _movement(wrong, 0.6, [], rng, rate))
            parts.append(np.full(int(rate * 0.3), parts[-1][-1]))
            dz -= wrong
        parts.append(parts[-1][-1] + _movement(dz, 1.8 * slow, pauses, rng, rate, n_sub))

    move(-0.30)
    parts.append(np.full(int(rate * rng.uniform(0.3, 0.5) * slow), parts[-1][-1]))
    n_unscrew = int(rate * rng.uniform(1.8, 2.2) * (1.3 if sluggish else 1.0))
    t = np.arange(n_unscrew) / rate
    parts.append(parts[-1][-1] + 1e-3 * np.sin(2 * np.pi * 6.0 * t))  # hex driver
    parts.append(np.full(int(rate * rng.uniform(0.2, 0.4)), parts[-1][-1]))
    move(+0.30)
    parts.append(np.full(int(rate * rng.uniform(0.2, 0.4)), parts[-1][-1]))
    z = 0.45 + np.concatenate(parts)
    lateral = rng.uniform(-0.01, 0.01, 2)[None, :] * _minimum_jerk(len(z))[:, None]
    xyz = np.column_stack([lateral, z]) + noise * rng.standard_normal((len(z), 3))
    return np.arange(len(z)) / rate, xyz


# --- the README example's files -------------------------------------------------------


def _clear(folder: Path, prefix: str) -> None:
    """Remove files a previous run wrote here, so a glob sees only this run's set."""
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob(f"{prefix}_*"):
        old.unlink()


def write_style_set(folder: Path, prefix: str, style: SegmentHMM, n_files: int,
                    seconds: float, rng: np.random.Generator,
                    suffix: str = ".csv") -> list[Path]:
    """``n_files`` trajectories of ``style``, each about ``seconds`` long at 50 Hz."""
    _clear(folder, prefix)
    n_segments = max(int(seconds * DEMO_RATE) // style.segment, 1)
    paths = []
    for i in range(n_files):
        signal, _ = style.sample(n_segments, rng)
        path = folder / f"{prefix}_{i + 1:03d}{suffix}"
        save_trajectory(path, signal, DEMO_COLUMNS, time=np.arange(len(signal)) / DEMO_RATE)
        paths.append(path)
    return paths


def write_operations(folder: Path, n_operations: int, n_sluggish: int,
                     rng: np.random.Generator, suffix: str = ".csv") -> pd.DataFrame:
    """Operations ``op_001 ..``, the sluggish ones at random numbers; returns the labels."""
    if not 0 <= n_sluggish <= n_operations:
        raise ValueError(f"n_sluggish must be in [0, {n_operations}], got {n_sluggish}")
    _clear(folder, "op")
    sluggish = np.zeros(n_operations, dtype=bool)
    sluggish[rng.choice(n_operations, n_sluggish, replace=False)] = True
    names = []
    for i, slow in enumerate(sluggish):
        time, xyz = operation(rng, bool(slow))
        names.append(f"op_{i + 1:03d}")
        save_trajectory(folder / f"{names[-1]}{suffix}", xyz, OPERATION_COLUMNS, time=time)
    return pd.DataFrame({"trajectory": names,
                         "label": np.where(sluggish, "sluggish", "smooth")})


#: the reach case: a user's 20 demonstrations of 2-D reaches at 50 Hz, and comparison
#: sets from the same generator with a new seed, each changed in one way only (or not
#: at all: ``new_seed``), with the truth of each
REACH_CASE = {
    "new_seed": ({}, "indistinguishable"),
    "bang_bang": ({"profile": "constant_speed"}, "differs"),
    "slower": ({"tempo": 1.3}, "differs"),
    "offset_small": ({"offset": 0.1}, "differs"),
    "noise_x5": ({"noise": 0.05}, "differs"),
    "offset_large": ({"offset": 0.5}, "differs"),
    "half_amplitude": ({"amplitude": 0.5}, "differs"),
}
REACH_COLUMNS = ("x", "y")


def write_reach_case(out: str | Path, seed: int = 0, n_files: int = 20) -> dict[str, Path]:
    """The reach case under ``out``: ``demos/`` and one folder per ``REACH_CASE`` set,
    ``n_files`` CSV files each (time, x, y); returns the folder of each set."""
    out = Path(out)
    names = ["demos", *REACH_CASE]
    rngs = dict(zip(names, np.random.default_rng([seed, 1]).spawn(len(names))))
    folders = {}
    for name in names:
        generator = ReachGenerator(**REACH_CASE.get(name, ({}, ""))[0])
        folders[name] = folder = out / name
        _clear(folder, "reach")
        for i, signal in enumerate(generator.sample(n_files, rngs[name])):
            save_trajectory(folder / f"reach_{i + 1:03d}.csv", signal, REACH_COLUMNS,
                            time=np.arange(len(signal)) / generator.rate)
    return folders


def write_examples(out: str | Path, seed: int = 0, n_demos: int = 10, n_rollouts: int = 8,
                   n_other: int = 8, seconds: float = 60.0, n_operations: int = 40,
                   n_sluggish: int = 10, policy_weight: float = 0.3) -> dict[str, Path]:
    """Write the README example's files under ``out``; returns the folder of each set.

    The rollouts come from ``blend(EXPERT, OTHER, policy_weight)``: a policy that
    imitates the demonstrator, but not perfectly.
    """
    out = Path(out)
    rngs = dict(zip(("demos", "rollouts", "other", "operations"),
                    np.random.default_rng(seed).spawn(4)))
    write_style_set(out / "demos", "demo", EXPERT, n_demos, seconds, rngs["demos"])
    write_style_set(out / "rollouts", "rollout", blend(EXPERT, OTHER, policy_weight),
                    n_rollouts, seconds, rngs["rollouts"])
    write_style_set(out / "other", "other", OTHER, n_other, seconds, rngs["other"])
    labels = write_operations(out / "operations", n_operations, n_sluggish,
                              rngs["operations"])
    with atomic_path(out / "labels.csv") as tmp:
        labels.to_csv(tmp, index=False)
    write_reach_case(out / "reaches", seed)
    return ({name: out / name for name in rngs} | {"labels": out / "labels.csv"}
            | {"reaches": out / "reaches"})


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m hmmskill.examples",
        description="Write the example trajectory files of the README's 'Use it on your "
                    "own data' section.")
    parser.add_argument("out", help="folder to write demos/, rollouts/, other/, "
                                    "operations/ and labels.csv into")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    for name, path in write_examples(args.out, seed=args.seed).items():
        count = "" if path.is_file() else f" ({len(list(path.iterdir()))} files)"
        print(f"{name}: {path}{count}")


if __name__ == "__main__":
    main()
