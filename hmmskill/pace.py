"""Pace in closed loop (paper 001, "eliminating sluggish motion"): the skill model takes
over from an operator who falls behind a good operator's pace, and hands back once the
operator has caught up.

A `PaceExecutor` sits between a teleoperator and the robot, as a
`hmmskill.correction.Corrector` does, but what it watches is time, not likelihood. The
point of the task the robot has reached is the filtered HMM state ``argmax P(q_t | o_1 ..
o_t)`` of the executed windows together with a progress coordinate (e.g. the tool's
height). Calibration on operations of a good operator (`fit`) records, for every such
point, the latest window at which any of them was still there. An operation still at a
point later than that (plus `slack` windows) has fallen behind every calibration
operation: it is running slow. Then the robot plays on from the reference performance
(the best-ranked operation) at the aligned point of the task: its commands, sample by
sample, on the `channels` given (all of them by default: a slow operator hesitates over
the gripper and the driver too, and a reference that moves the arm on while the
operator's gripper lags behind would lift before the grasp).

Hand-back: when the operator's own command agrees with the reference's at the played
sample (every channel within `agree_tol` of the reference's range on it) for
`agree_samples` samples in a row. That is the operator doing what the reference does at
the same moment, i.e. caught up; a hand-back on anything else (a time-out, the end of a
state) returns the arm to an operator who is still at an earlier point of the task and
would drive it back there.

Alignment: the earliest reference sample, not before the last one played, in the
robot's state whose progress is within `progress_tol` of the nearest one. Earliest,
because a flat stretch of progress (the tool held at one height while grasping) has many
equally near samples, and playing on from the last of them would skip what the
reference did there (a lift before the grasp); never before the last played, because
what the robot did under the reference is done (re-aligning behind it would replay the
end of a lift again and again). The price of "earliest": an operation taken over late
on a flat stretch has the reference redo that stretch.

Knows arrays, an HMM, an encoder and a `Reference`; nothing of any world.
"""

from __future__ import annotations

import numpy as np

from hmmskill.correction import ForwardFilter, Reference


class PaceExecutor:
    """Takes over from a slow operator with the reference's commands; hands back on agreement.

    hmm, encoder: the skill model and its fitted symbol encoder; reference: a
    `hmmskill.correction.Reference` (its progress in the same coordinate as the
    calibration's and the live one). channels: the command columns played from the
    reference while it has the robot (the others always pass). slack: windows an
    operation may stay at a point of the task beyond the latest calibration window
    there before the executor takes over (0: any later is slow). progress_tol: how near
    in progress two points count as the same (in the progress coordinate's unit).
    agree_samples: consecutive samples of agreement that hand the robot back;
    agree_tol: how near the operator's command must be to the reference's, as a share
    of the range of the reference's command on each channel. tracking: where the first
    of `channels` is the rate of the (first) progress coordinate per unit of time, the
    gain (1 / time) of a pull toward the reference's progress at the played sample:
    velocity commands played open loop keep any offset of the aligned point for good
    (a grasp attempted above the handle), the pull removes it (0: pure play).

    `fit(sequences, progress)` calibrates on a good operator's operations and learns
    `states_`, `progress_` and `elapsed_`: per calibration window, its filtered state,
    the progress at its last sample and its number (0-based) in its operation.

    Per operation, as `Corrector`: `reset()`, then for each sample `command(proposed,
    progress)`, and at each window's last sample, before that sample's command,
    `observe(executed, proposed)`. `weight` is the reference's share of the last command
    (0 or 1); `log` keeps per window the state, the window's number, the calibrated
    bound there and whether the executor judged the operation slow; `aligned` the
    reference sample played at each sample (-1 where the operator's command passed).
    """

    def __init__(self, hmm, encoder, reference: Reference, channels=(0, 1, 2),
                 slack: int = 0, progress_tol: float = 0.005, agree_samples: int = 40,
                 agree_tol: float = 0.05, tracking: float = 0.0):
        n_channels = reference.commands.shape[1]
        if not channels or not all(0 <= c < n_channels for c in channels):
            raise ValueError(f"channels must name columns of the reference's {n_channels} "
                             f"commands, got {channels!r}")
        if slack < 0:
            raise ValueError(f"slack must be >= 0 windows, got {slack!r}")
        if not progress_tol >= 0:
            raise ValueError(f"progress_tol must be >= 0, got {progress_tol!r}")
        if agree_samples < 1:
            raise ValueError(f"agree_samples must be >= 1, got {agree_samples!r}")
        if not agree_tol >= 0:
            raise ValueError(f"agree_tol must be >= 0, got {agree_tol!r}")
        if not tracking >= 0:
            raise ValueError(f"tracking must be >= 0, got {tracking!r}")
        self.hmm, self.encoder, self.reference = hmm, encoder, reference
        self.channels = channels
        self.slack, self.progress_tol = slack, progress_tol
        self.agree_samples, self.agree_tol = agree_samples, agree_tol
        self.tracking = tracking
        self.reset()

    def fit(self, sequences, progress) -> PaceExecutor:
        """Calibrates on a good operator's operations.

        sequences: their symbol sequences; progress: per operation, the progress
        coordinate at every sample, (T,) or (T, p), as `command` will be given it.
        """
        if len(sequences) == 0 or len(sequences) != len(progress):
            raise ValueError(f"sequences and progress must hold one entry per calibration "
                             f"operation (at least one), got {len(sequences)} and "
                             f"{len(progress)}")
        states, places, elapsed = [], [], []
        p = self.reference.progress.shape[1]
        for i, (seq, prog) in enumerate(zip(sequences, progress)):
            prog = np.asarray(prog, dtype=float).reshape(len(prog), -1)
            ends = np.arange(len(seq)) * self.encoder.effective_hop + self.encoder.window - 1
            if prog.shape[1] != p or len(seq) == 0 or ends[-1] >= len(prog):
                raise ValueError(f"progress[{i}] has shape {prog.shape}: it needs {p} "
                                 f"column(s), as the reference's, and a row for each sample "
                                 f"of the {len(seq)} windows of sequences[{i}]")
            f = ForwardFilter(self.hmm)
            for s in seq:
                f.update(s)
                states.append(f.state)
            places.append(prog[ends])
            elapsed.append(np.arange(len(seq)))
        self.states_ = np.asarray(states)
        self.progress_ = np.concatenate(places)
        self.elapsed_ = np.concatenate(elapsed)
        return self

    def bound(self, state: int, progress) -> int:
        """The latest calibration window at this point of the task: in `state` (else the
        nearest state visited), with progress within `progress_tol` of the nearest."""
        gap = np.abs(self.states_ - state)
        same = np.flatnonzero(gap == gap.min())
        distance = np.linalg.norm(self.progress_[same] - np.asarray(progress, float), axis=1)
        return int(self.elapsed_[same[distance <= distance.min() + self.progress_tol]].max())

    def aligned_sample(self, state: int, progress, start: int = 0) -> int:
        """The earliest reference sample from `start` on in `state` (else the nearest state
        visited from there) whose progress is within `progress_tol` of the nearest."""
        ref = self.reference
        gap = np.abs(ref.states[start:] - state)
        same = np.flatnonzero(gap == gap.min())
        distance = np.linalg.norm(ref.progress[start:][same] - np.asarray(progress, float),
                                  axis=1)
        return start + int(same[distance <= distance.min() + self.progress_tol][0])

    def reset(self) -> None:
        self.filter = ForwardFilter(self.hmm)
        self._span = np.ptp(self.reference.commands[:, list(self.channels)], axis=0)
        self._windows = 0      # windows observed so far
        self._judge = False    # a window has ended whose point is not yet judged
        self._cursor = None    # the reference sample played, while the executor has the robot
        self._played = 0       # the last reference sample played (0 before any)
        self._agreeing = 0     # consecutive samples of agreement
        self.weight = 0.0
        self.log = {"state": [], "window": [], "bound": [], "slow": []}
        self.aligned = []

    def observe(self, executed: np.ndarray, proposed: np.ndarray) -> None:
        """Takes the executed window in (the proposal is not judged: pace is the arm's)."""
        window = np.asarray(executed, dtype=float).reshape(self.encoder.window, -1)
        self.filter.update(self.encoder.encode(window)[0])
        self._windows += 1
        self._judge = True

    def command(self, proposed, progress) -> np.ndarray:
        """The command for the robot: the operator's, or the reference's played on."""
        out = np.array(proposed, dtype=float)
        if self._judge:  # the window's last sample: its progress is known only now
            self._judge = False
            self._take_over_if_slow(progress)
        if self._cursor is not None:
            gap = np.abs(out - self.reference.commands[self._cursor])[list(self.channels)]
            agrees = np.all(gap <= self.agree_tol * self._span)
            self._agreeing = self._agreeing + 1 if agrees else 0
            if self._agreeing >= self.agree_samples:
                self._cursor = None
        if self._cursor is None:
            self.weight = 0.0
            self.aligned.append(-1)
            return out
        out[list(self.channels)] = self.reference.commands[self._cursor, list(self.channels)]
        lag = self.reference.progress[self._cursor, 0] - np.ravel(progress)[0]
        out[self.channels[0]] += self.tracking * lag
        self.aligned.append(self._cursor)
        self._played = self._cursor
        self._cursor = min(self._cursor + 1, len(self.reference.commands) - 1)
        self.weight = 1.0
        return out

    def _take_over_if_slow(self, progress) -> None:
        state, window = self.filter.state, self._windows - 1
        limit = self.bound(state, progress) + self.slack
        slow = window > limit
        if slow and self._cursor is None:
            # What the robot did under the reference is done: alignment never goes back.
            self._cursor = self.aligned_sample(state, progress, self._played)
            self._agreeing = 0
        for key, value in (("state", state), ("window", window), ("bound", limit),
                           ("slow", slow)):
            self.log[key].append(value)
