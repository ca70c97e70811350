"""Correction in closed loop (paper 001, "correction"): the skill model between operator and robot.

A `Corrector` sits between a teleoperator and the robot. Window by window it asks a
mistake monitor (`hmmskill.monitor.MistakeMonitor`, or `Threshold` on the forward
score's increment) whether the operator's proposed motion is likely, given what the
robot has actually done so far: the monitor reads the executed windows o_1 .. o_{t-1}
followed by o'_t, the window the operator's commands would make. While it passes, the
operator's commands go to the robot unchanged. When it flags, the robot substitutes the
command a reference performance (the best-ranked operation) gave at the aligned point of
the task, until the operator's proposed windows are likely again.

Alignment: the forward (filtered) posterior ``P(q_t | o_1 .. o_t)`` over the executed
windows says which state of the task the robot is in; the reference's Viterbi path gives
each of its samples a state; the aligned point is the reference sample in that state
nearest to the robot in a progress coordinate (e.g. the tool's height). From there the
reference plays on, sample by sample, for as long as the substitution lasts: what the
best performance commanded from the same stage of the task and the same place. (Playing
on, rather than re-aligning every sample, keeps a robot aligned with a pause of the
reference from staying in it.)

Knows arrays, an HMM and an encoder; nothing of any world.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hmmskill.monitor import window_end_samples


class ForwardFilter:
    """The scaled forward recursion of an HMM, one symbol at a time.

    `alpha` is the filtered posterior ``P(q_t | o_1 .. o_t)``; before any symbol it is None.
    """

    def __init__(self, hmm):
        self._start = np.asarray(hmm.startprob_, dtype=float)
        self._trans = np.asarray(hmm.transmat_, dtype=float)
        self._emissions = [np.asarray(B, dtype=float) for B in hmm.emissionprob_]
        self.alpha = None

    def _emission(self, symbol) -> np.ndarray:
        """``b_j(o) = prod_r B_r[j, o_r]`` for one symbol (an int, or one per stream)."""
        symbol = np.atleast_1d(np.asarray(symbol, dtype=np.int64)).ravel()
        if len(symbol) != len(self._emissions):
            raise ValueError(f"symbol {symbol.tolist()} has {len(symbol)} stream(s); the HMM "
                             f"has {len(self._emissions)}")
        out = np.ones(len(self._start))
        for B, s in zip(self._emissions, symbol):
            out = out * B[:, s]
        return out

    def predictive(self) -> np.ndarray:
        """``P(q_t | o_1 .. o_{t-1})``: the state distribution the next symbol meets."""
        return self._start if self.alpha is None else self.alpha @ self._trans

    def update(self, symbol) -> float:
        """Takes the symbol in; returns its ``log P(o_t | o_1 .. o_{t-1})``."""
        joint = self.predictive() * self._emission(symbol)
        total = joint.sum()
        if total > 0:
            self.alpha = joint / total
        else:  # impossible under the model (no floor): keep the prediction, do not crash
            self.alpha = self.predictive()
        with np.errstate(divide="ignore"):
            return float(np.log(total))

    @property
    def state(self) -> int:
        """The most probable current state (the first state before any symbol)."""
        return int(np.argmax(self.predictive() if self.alpha is None else self.alpha))


@dataclasses.dataclass(frozen=True)
class Reference:
    """A reference performance as the corrector uses it, one row per sample.

    commands: (T, c) what it commanded; states: (T,) the HMM state each sample belongs to
    (its Viterbi path, each sample taking the state of the last window ended by then);
    progress: (T, p) where the task was (the coordinate that places the robot along it).
    """

    commands: np.ndarray
    states: np.ndarray
    progress: np.ndarray

    def __post_init__(self):
        n = len(self.commands)
        if np.ndim(self.commands) != 2 or n == 0:
            raise ValueError(f"Reference.commands must be a non-empty (T, c) array, "
                             f"got shape {np.shape(self.commands)}")
        for name in ("states", "progress"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"Reference.{name} has {len(getattr(self, name))} rows, "
                                 f"commands has {n}")

    @classmethod
    def from_performance(cls, hmm, symbols, commands, progress, window: int, hop: int):
        """The reference of one performance: its symbols' Viterbi path spread over samples."""
        commands = np.asarray(commands, dtype=float)
        progress = np.asarray(progress, dtype=float).reshape(len(commands), -1)
        _, path = hmm.viterbi(symbols)
        ends = window_end_samples(len(path), window, hop)
        last = np.searchsorted(ends, np.arange(len(commands)), side="right") - 1
        return cls(commands, path[np.maximum(last, 0)], progress)

    def aligned_sample(self, state: int, progress) -> int:
        """The sample in `state` (else in the nearest state visited) nearest in progress."""
        gap = np.abs(self.states - state)
        candidates = np.flatnonzero(gap == gap.min())
        distance = np.linalg.norm(self.progress[candidates] - np.asarray(progress, float),
                                  axis=1)
        return int(candidates[np.argmin(distance)])


class Threshold:
    """The plain monitor: alarm where ``log P(o_t | o_1 .. o_{t-1})`` < `log_likelihood`.

    Has what the corrector reads of a monitor: `statistics(sequence)` (per window, higher
    is more unusual: here minus the increment) and `threshold_` (alarm above it).
    """

    def __init__(self, hmm, log_likelihood: float):
        self.hmm = hmm
        self.threshold_ = -float(log_likelihood)

    def statistics(self, sequence) -> np.ndarray:
        return -self.hmm.log_increments(sequence)


class Corrector:
    """Passes likely operator commands; substitutes the reference's while flagged.

    hmm, encoder: the skill model and its (fitted) symbol encoder; reference: a
    `Reference`; detector: a fitted monitor with `statistics(sequence)` (causal, one per
    window) and `threshold_`, as `hmmskill.monitor.MistakeMonitor` and `Threshold`
    have; it alarms where the statistic exceeds the threshold. channels: the command
    columns the model judges and substitutes (the others always pass: a model of Z
    motion knows nothing of the gripper). release_windows: consecutive likely windows
    that end a substitution.
    takeover, blend: samples over which the command passes from the operator to the
    reference on an alarm, and back on release, along a minimum-jerk ramp (0: at once;
    a short take-over stops a mistake sooner, at the price of a jerk). max_samples:
    the longest substitution (0: no limit); it also ends where the reference does.
    After such a forced release an alarm must end before a new one can start: a robot
    held where the training never went (past the end of the task) would otherwise look
    unlikely, and keep the operator out, for ever.

    Per operation: `reset()`, then for each sample `command(proposed, progress)`, and at
    each window's last sample, before that sample's command, `observe(executed, proposed)`
    with the window of the signal as executed and as the operator's commands would have
    made it. `log` keeps, per window, the monitor's statistic of the operator's window,
    the flag and the state; `aligned` the reference sample used at each substituted
    sample (-1 if none);
    `weight` the reference's share of the last command (0: the operator's passed whole).
    """

    def __init__(self, hmm, encoder, reference: Reference, detector, channels=(0,),
                 release_windows: int = 1, takeover: int = 0, blend: int = 0,
                 max_samples: int = 0):
        if release_windows < 1:
            raise ValueError(f"release_windows must be >= 1, got {release_windows!r}")
        for name, value in (("takeover", takeover), ("blend", blend),
                            ("max_samples", max_samples)):
            if value < 0:
                raise ValueError(f"{name} must be >= 0 samples, got {value!r}")
        n_channels = reference.commands.shape[1]
        if not channels or not all(0 <= c < n_channels for c in channels):
            raise ValueError(f"channels must name columns of the reference's {n_channels} "
                             f"commands, got {channels!r}")
        self.hmm, self.encoder, self.reference = hmm, encoder, reference
        self.detector = detector
        self.channels = list(channels)
        self.release_windows = release_windows
        self.takeover, self.blend, self.max_samples = takeover, blend, max_samples
        self.reset()

    def reset(self) -> None:
        self.filter = ForwardFilter(self.hmm)
        self.substituting = False
        self._likely_run = 0
        self._held = 0         # samples of the current substitution
        self._muted = False    # after a forced release, until the alarm ends
        self._executed = []  # the executed windows' symbols so far
        self.log = {"statistic": [], "flag": [], "state": []}
        self.aligned = []
        self._cursor = None
        self._ramp = 0.0  # how far the command has passed to the reference, 0 .. 1
        self.weight = 0.0

    def _symbol(self, window: np.ndarray):
        window = np.asarray(window, dtype=float).reshape(self.encoder.window, -1)
        return self.encoder.encode(window)[0]

    def observe(self, executed: np.ndarray, proposed: np.ndarray) -> bool:
        """Judges one window of the operator's proposal, then takes the executed one in."""
        symbol = self._symbol(executed)
        # Where every command of the window passed, the proposal is what was executed.
        offer = symbol if np.array_equal(executed, proposed) else self._symbol(proposed)
        statistic = float(self.detector.statistics(np.array([*self._executed, offer]))[-1])
        flagged = statistic > self.detector.threshold_
        self._executed.append(symbol)
        self.filter.update(symbol)
        if self._muted:
            self._muted = flagged
        elif flagged:
            self._held = self._held if self.substituting else 0
            self.substituting, self._likely_run = True, 0
        elif self.substituting:
            self._likely_run += 1
            self.substituting = self._likely_run < self.release_windows
        for key, value in (("statistic", statistic), ("flag", flagged),
                           ("state", self.filter.state)):
            self.log[key].append(value)
        return flagged

    def command(self, proposed, progress) -> np.ndarray:
        """The command for the robot: the operator's, or the reference's where flagged."""
        out = np.array(proposed, dtype=float)
        if self.substituting:
            self._ramp = min(self._ramp + 1.0 / self.takeover, 1.0) if self.takeover else 1.0
        else:
            self._ramp = max(self._ramp - 1.0 / self.blend, 0.0) if self.blend else 0.0
        weight = self.weight = minimum_jerk(self._ramp)
        if weight == 0:
            self._cursor = None
            self.aligned.append(-1)
            return out
        if self._cursor is None:  # a substitution starts: align once
            self._cursor = self.reference.aligned_sample(self.filter.state, progress)
        else:  # then play the reference on (holding its last sample at its end)
            self._cursor = min(self._cursor + 1, len(self.reference.commands) - 1)
        self._held += self.substituting
        if self.substituting and (self._cursor == len(self.reference.commands) - 1
                                  or self._held == self.max_samples):
            self.substituting, self._muted = False, True
        reference = self.reference.commands[self._cursor, self.channels]
        out[self.channels] = weight * reference + (1.0 - weight) * out[self.channels]
        self.aligned.append(self._cursor)
        return out


def minimum_jerk(s: float) -> float:
    """The minimum-jerk ramp 10 s^3 - 15 s^4 + 6 s^5 from 0 to 1 on [0, 1]."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
