"""The simulated operator run through a corrector in the SM^2 physics, and what came of it.

`run_operation` re-runs operation `index` (the same operator, seed and rest posture as
`record_operation`) with a corrector between the hand controller and the arm: the
corrector sees every window of the signal as executed and as the operator's commands
would have made it, and returns the command the arm gets. `outcome` measures a run from
its physics: the ORU unscrewed and lifted, duration, path length and jerk of the tool,
and how much of each planted mistaken command reached the arm.

What the corrector is told the operator "would have made" uses the one fact of this
world it needs: the arm tracks the commanded Z velocity (the Task's resolved-rate IK),
so a different command over a window moves Z by its integral (Cartesian space) and
changes the measured velocity by the difference (velocity space). The corrector itself
knows no physics (`hmmskill.correction`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hmmskill.worlds.sm2 import arm, ik
from hmmskill.worlds.sm2.operator import OperatorParams
from hmmskill.worlds.sm2.record import _operation, _run, start_operation

#: The spaces whose signal the commanded Z velocity drives, and how it is read.
SPACES = {
    "cartesian": lambda observation: observation["end_effector_position"][2],
    "velocity": lambda observation: observation["end_effector_velocity"][2],
}
#: Share of the planned lift (the Task's reward) at which the ORU counts as removed.
SUCCESS_LIFT = 0.8


def proposed_window(space: str, executed, operator_vz, executed_vz, sample_rate: float):
    """The window of signal the operator's commands would have made from where the arm was.

    executed: the window's signal as measured (n samples, the last one now); operator_vz,
    executed_vz: the Z-velocity commands of the n samples before each of them (the
    command applied from sample k - 1 to k). Equal commands give the measured window.
    """
    gap = np.asarray(operator_vz, float) - np.asarray(executed_vz, float)
    if space == "cartesian":
        moved = np.concatenate([[0.0], np.cumsum(gap[1:])]) / sample_rate
        return np.asarray(executed, float) + moved
    if space == "velocity":
        return np.asarray(executed, float) + gap
    raise ValueError(f"correction runs in the spaces {tuple(SPACES)}, got {space!r}")


@dataclasses.dataclass
class ClosedLoopRun:
    """One corrected operation: `operation` as the arm did it (its commands are the
    executed ones), `proposed` (T, 3) the operator's commands, `operator_share` (T,) how
    much of each reached the arm (the corrector's 1 - weight: 1 passed, 0 replaced),
    `timed_out` if the operator had not finished by max_duration (the arm then stops
    where it is)."""

    operation: object
    proposed: np.ndarray
    operator_share: np.ndarray
    timed_out: bool

    @property
    def substituted(self) -> np.ndarray:
        """(T,) where the arm got (some of) the reference's command instead."""
        return self.operator_share < 1.0


class PlantedMistakes:
    """An oracle in place of a monitor, for the correction's upper bound: it alarms at each
    window whose last command belongs to a planted mistake. It knows that from the
    simulated operator (`run_operation` tells it), which no real monitor can."""

    threshold_ = 0.5

    def __init__(self):
        self.now = False

    def watch(self, proposed_vz, onsets) -> None:
        """Whether the last of the operator's commands so far is part of a planted mistake."""
        last = len(proposed_vz) - 1
        self.now = any(onset <= last and len(mistake_spans(proposed_vz, [onset])[0])
                       > last - onset for onset in onsets)

    def statistics(self, sequence) -> np.ndarray:
        return np.append(np.zeros(len(sequence) - 1), float(self.now))


def run_operation(index, corrector, space, window, hop, params=OperatorParams(), seed=0,
                  world=arm.WorldParams(), ik_params=ik.IKParams(), max_duration=90.0,
                  oracle=None, engine="compiled"):
    """Operation `index` of the study seeded by `seed`, with `corrector` in the loop.

    The corrector is called as `hmmskill.correction.Corrector` documents: `reset()`, then
    per sample `observe(executed, proposed)` when a window of `window` samples (every
    `hop`) ends, and `command(proposed, progress)`, with progress the tool's height,
    after which its `weight` is the reference's share of that command. oracle: a
    `PlantedMistakes` (the corrector's monitor) to tell what the operator is doing.
    engine: how the arm is stepped (`record.ENGINES`).
    """
    if space not in SPACES:
        raise ValueError(f"correction runs in the spaces {tuple(SPACES)}, got {space!r}")
    quality, operator, env = start_operation(index, params, seed, world, ik_params)
    limit = int(round(max_duration * world.sample_rate))
    fs = world.sample_rate
    signal, proposed, executed, phase, share = [], [], [], [], []
    timed_out = False
    corrector.reset()

    def next_command(observation):
        nonlocal timed_out
        k = len(proposed)
        if k >= limit:
            timed_out = not operator.done
            return None
        command = operator.act(observation)
        if command is None:
            return None
        signal.append(float(SPACES[space](observation)))
        if k >= window - 1 and (k - window + 1) % hop == 0:
            start = k - window + 1
            before = slice(max(start - 1, 0), k)
            op_vz = [p[0] for p in proposed[before]]
            ex_vz = [e[0] for e in executed[before]]
            if start == 0:  # nothing was commanded before the first sample
                op_vz, ex_vz = [0.0, *op_vz], [0.0, *ex_vz]
            measured = np.array(signal[start:])
            if oracle is not None:
                oracle.watch([p[0] for p in proposed], operator.mistake_onsets)
            corrector.observe(measured, proposed_window(space, measured, op_vz, ex_vz, fs))
        out = corrector.command(command, [observation["end_effector_position"][2]])
        share.append(1.0 - corrector.weight)
        proposed.append(command)
        executed.append(out)
        phase.append(operator.phase_index)
        return out

    log = _run(env, next_command, max_duration + 2.0 / fs, engine)
    operation = _operation(log, index, quality, phase, operator.mistake_onsets,
                           env.task.rest_posture)
    return ClosedLoopRun(operation, np.asarray(proposed), np.asarray(share), timed_out)


def mistake_spans(proposed_vz, onsets) -> list[np.ndarray]:
    """The samples of each planted mistaken command: from its onset while the operator's
    Z velocity keeps the onset's sign (a wrong-way sub-movement, or the part of the lift
    beyond its target; both end in a pause)."""
    proposed_vz = np.asarray(proposed_vz, float)
    spans = []
    for onset in onsets:
        sign = np.sign(proposed_vz[onset])
        same = np.sign(proposed_vz[onset:]) == sign
        end = onset + (int(np.argmin(same)) if not same.all() else len(same))
        spans.append(np.arange(onset, max(end, onset + 1)))
    return spans


def outcome(operation, run=None, world=arm.WorldParams()) -> dict:
    """What a run achieved, from its physics and commands.

    success: the ORU came free and was lifted at least SUCCESS_LIFT of the planned lift
    (the Task's reward) by the end; duration (s); path_length (m) of the tool centre
    point; rms_jerk (m/s^3) of it, by third differences at the logging rate;
    mistakes: planted mistaken commands; mistakes_executed: those of which more than half
    reached the arm (by the operator's commanded displacement over the mistake, each
    sample weighted by its share that reached the arm); executed_share: that share,
    mean over them. run: the `ClosedLoopRun` of `operation` (None: a raw run, where
    every command of the operator reached the arm).
    """
    fs = operation.sample_rate
    position = np.column_stack([operation.xy, operation.z])
    jerk = np.diff(position, 3, axis=0) * fs**3
    proposed_vz = operation.command_vz if run is None else run.proposed[:, 0]
    passed = np.ones(len(proposed_vz)) if run is None else run.operator_share
    shares = []
    for span in mistake_spans(proposed_vz, operation.mistake_onsets):
        wanted = np.abs(proposed_vz[span])
        shares.append(float((wanted * passed[span]).sum() / wanted.sum()) if wanted.sum()
                      else float(passed[span].mean()))
    lift = operation.unit_height[-1] / world.start_height
    return {
        "success": bool(operation.screw_angle[-1] >= 2 * np.pi * world.release_turns
                        and lift >= SUCCESS_LIFT),
        "duration": operation.duration,
        "path_length": float(np.linalg.norm(np.diff(position, axis=0), axis=1).sum()),
        "rms_jerk": float(np.sqrt(np.mean(np.sum(jerk**2, axis=1)))),
        "mistakes": len(shares),
        "mistakes_executed": int(sum(s > 0.5 for s in shares)),
        "executed_share": float(np.mean(shares)) if shares else float("nan"),
    }
