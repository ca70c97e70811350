"""The SM^2 monitor's held-out protocol: folds, calibration apart from fitting and
testing, false alarms counted outside the tolerances only, and window features that see
a reversal of the motion where the amplitude spectrum cannot."""

import dataclasses

import numpy as np
import pytest

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.monitor import MahalanobisMonitor, MistakeMonitor
from hmmskill.spectra import SIGNED, short_time_spectra
from studies._app.config import EncoderConfig, HMMConfig
from studies.sm2.detection import measure, minutes_outside, score_fold
from studies.sm2.folds import CALIBRATION, fit_folds, stratified_folds
from studies.sm2.schema import MonitorConfig, Sm2Velocity

FS = 40.0


@dataclasses.dataclass
class FakeOperation:
    """What the monitor reads of a `hmmskill.worlds.sm2.Operation`."""

    index: int
    quality: str
    z: np.ndarray
    vz: np.ndarray
    mistake_onsets: np.ndarray

    @property
    def t(self):
        return np.arange(len(self.z)) / FS

    @property
    def sample_rate(self):
        return FS

    @property
    def duration(self):
        return len(self.z) / FS


def bell(n, sign=-1.0):
    s = (np.arange(n) + 0.5) / n
    return sign * 30 * s**2 * (1 - s) ** 2


def move(rng, reversal_at=None):
    """A pause, a downward move, a pause, an upward move (velocity), with noise; with a
    reversal: a short upward move planted in the middle of the downward one."""
    parts = [np.zeros(int(rng.integers(20, 40))), bell(int(rng.integers(70, 90))),
             np.zeros(int(rng.integers(20, 40))), bell(int(rng.integers(70, 90)), +1.0),
             np.zeros(20)]
    onsets = []
    if reversal_at is not None:
        down = parts[1]
        cut = int(reversal_at * len(down))
        parts[1] = np.concatenate([down[:cut], bell(16, +1.0), down[cut:]])
        onsets.append(len(parts[0]) + cut)
    vz = np.concatenate(parts) + 0.01 * rng.standard_normal(sum(map(len, parts)))
    return vz, np.array(onsets, dtype=int)


def operations(n=30, seed=0):
    rng = np.random.default_rng(seed)
    qualities = ["smooth"] * (n - n // 3) + ["mistaken"] * (n // 3)
    out = []
    for i, quality in enumerate(qualities):
        vz, onsets = move(rng, rng.uniform(0.3, 0.6) if quality == "mistaken" else None)
        out.append(FakeOperation(i, quality, np.cumsum(vz) / FS, vz, onsets))
    return out


def study(**monitor):
    return Sm2Velocity(n_operations=30, encoder=EncoderConfig(window=16, hop=8, n_levels=8),
                       hmm=HMMConfig(n_iter=3),
                       monitor=MonitorConfig(**{"compare": ["increment"], **monitor}))


class Ctx:
    def seed_for(self, purpose):
        return 7


def test_stratified_folds_partition_and_share_each_quality():
    qualities = np.array(["smooth"] * 13 + ["sluggish"] * 4 + ["mistaken"] * 8)
    folds = stratified_folds(qualities, 4, np.random.default_rng(1))
    joined = np.concatenate(folds)
    assert sorted(joined.tolist()) == list(range(len(qualities)))  # a partition
    for quality in ("smooth", "sluggish", "mistaken"):
        counts = [int((qualities[f] == quality).sum()) for f in folds]
        assert max(counts) - min(counts) <= 1, (quality, counts)
    again = stratified_folds(qualities, 4, np.random.default_rng(1))
    assert all(np.array_equal(a, b) for a, b in zip(folds, again))


def test_fit_calibrate_and_test_operations_are_disjoint():
    ops = operations()
    folds = stratified_folds([op.quality for op in ops], 3, np.random.default_rng(0))
    models = fit_folds(study(), ops, "waveform", 8, 3, 4, folds)
    for k, m in enumerate(models):
        assert not set(m.train) & set(m.test)
        assert not set(m.calibration) & (set(m.test) | set(m.train))
        assert set(m.calibration) <= set(folds[(k + 1) % 3])
        assert all(ops[i].quality == CALIBRATION for i in m.calibration)
        assert len(m.train) + len(m.calibration) + len(m.test) == len(ops)


def test_a_folds_threshold_never_sees_its_test_operations():
    ops = operations()
    folds = stratified_folds([op.quality for op in ops], 3, np.random.default_rng(0))
    cfg = study()

    def thresholds(operations):
        _, measured = measure(cfg, operations, folds, "waveform", 8, ["increment"], Ctx())
        return [d.threshold_ for d, _ in measured["increment"][0]]

    before = thresholds(ops)
    # Operation 0 is tested in one fold only; change it beyond recognition.
    k = next(k for k, f in enumerate(folds) if 0 in f)
    changed = list(ops)
    changed[0] = dataclasses.replace(ops[0], vz=ops[0].vz[::-1] * 3.0)
    after = thresholds(changed)
    assert after[k] == before[k]
    # ... while the folds it trains (or calibrates) do move: the check could fail.
    assert any(a != b for j, (a, b) in enumerate(zip(after, before)) if j != k)


def test_false_alarms_are_counted_outside_the_tolerance_only():
    op = FakeOperation(0, "mistaken", np.zeros(400), np.zeros(400), np.array([100]))
    tolerance = 40
    n_windows = (400 - 16) // 8 + 1
    ends = np.arange(n_windows) * 8 + 15
    statistic = np.zeros(n_windows)
    # Three alarms: inside the tolerance after the onset (window ends 119 and 135, two
    # separate alarms: both count as the detection, neither as false), and at end 303.
    for end in (119, 135, 303):
        statistic[np.flatnonzero(ends == end)] = 5.0
    scored = score_fold([statistic], 1.0, [op], 16, 8, tolerance)
    assert scored["hits"] == 1 and scored["onsets"] == 1 and scored["false"] == 1
    # False alarms per minute of the time in which an alarm is false: 400 - 41 samples.
    assert scored["minutes"] == pytest.approx((400 - 41) / FS / 60)
    assert minutes_outside(op, tolerance) == scored["minutes"]
    assert scored["false_alarms_per_minute"] == pytest.approx(1 / scored["minutes"])
    assert scored["detection_delay_s"] == pytest.approx((119 - 100) / FS)
    # An alarm just past the tolerance is a false one, and detects nothing.
    late = np.zeros(n_windows)
    late[np.flatnonzero(ends == 143)] = 5.0
    scored = score_fold([late], 1.0, [op], 16, 8, tolerance)
    assert scored["hits"] == 0 and scored["false"] == 1


@pytest.mark.parametrize("spectrum", SIGNED)
def test_window_features_of_the_signed_kinds_keep_the_direction(spectrum):
    x = np.cumsum(np.random.default_rng(3).standard_normal((64, 1)), axis=0)
    amplitude = short_time_spectra(x, 16, 8, "amplitude")
    assert np.allclose(amplitude, short_time_spectra(-x, 16, 8, "amplitude"))
    signed = short_time_spectra(x, 16, 8, spectrum)
    assert not np.allclose(signed, short_time_spectra(-x, 16, 8, spectrum))
    if spectrum == "waveform":
        assert np.array_equal(signed[2, 0], x[16:32, 0])
    if spectrum == "relative_waveform":
        assert np.array_equal(signed[2, 0], x[16:32, 0] - x[16, 0])
        assert np.allclose(signed, short_time_spectra(x + 5.0, 16, 8, spectrum))
    if spectrum == "signed":
        z = np.fft.fft(x[16:32, 0] * np.hamming(17)[:-1])
        assert np.allclose(signed[2, 0], np.concatenate([z.real, z.imag]))


@pytest.mark.parametrize("spectrum", ["amplitude", "waveform"])
def test_a_planted_reversal_is_seen_by_the_waveform_and_not_by_the_amplitude(spectrum):
    """Velocity: a reversal is the same move with the other sign, which the amplitude
    spectrum maps to the same symbols (inside it; windows over its edges differ); the
    waveform does not, and the skill HMM's monitor scores the reversal above every
    window of the same operation without it."""
    rng = np.random.default_rng(5)
    train = [move(rng)[0][:, None] for _ in range(30)]
    encoder = SymbolEncoder(window=16, hop=8, n_levels=16, spectrum=spectrum,
                            random_state=0).fit(train)
    hmm = DiscreteHMM(5, encoder.n_symbols_, "bakis", 2, random_state=0).fit(
        encoder.transform(train), n_iter=10, floor=1e-4)
    monitor = MistakeMonitor("increment", "window").fit(
        hmm, encoder.transform(train), sum(len(x) for x in train) / FS / 60)
    plain = np.concatenate([np.zeros(32), bell(80), np.zeros(30), bell(80, +1.0),
                            np.zeros(20)])
    down = slice(48, 72)  # windows 6 and 7 lie inside the downward move
    mirrored = plain.copy()  # ... reversed there, about the source's mean
    mirrored[down] = 2 * encoder.normalizer_.mean_[0] - plain[down]
    symbols = [encoder.encode(v[:, None]) for v in (plain, mirrored)]
    stats = [monitor.statistics(s) for s in symbols]
    inside = [6, 7]
    if spectrum == "amplitude":
        # blind inside the reversal: the same symbols as the plain move's
        assert all(symbols[0][w] == symbols[1][w] for w in inside)
    else:
        assert all(symbols[0][w] != symbols[1][w] for w in inside)
        assert stats[1][inside].max() > stats[0].max()


def test_the_mahalanobis_baseline_flags_windows_far_from_the_calibration():
    rng = np.random.default_rng(0)
    normal = [rng.standard_normal((200, 3)) for _ in range(5)]
    baseline = MahalanobisMonitor(alarm="window", alarms_per_minute=1.0).fit(normal, 10.0)
    far = np.vstack([rng.standard_normal((20, 3)), np.full((1, 3), 8.0)])
    stat = baseline.statistics(far)
    assert np.argmax(stat) == 20 and stat[20] > baseline.threshold_
    # The distance is Mahalanobis: a unit step along a low-variance axis counts more.
    squeezed = [x * [1.0, 1.0, 0.1] for x in normal]
    b = MahalanobisMonitor(alarm="window").fit(squeezed, 10.0)
    along = b.statistics(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    assert along[0] > along[1]
    with pytest.raises(ValueError, match="ridge"):
        MahalanobisMonitor(ridge=0.0)
    with pytest.raises(RuntimeError, match="not fitted"):
        MahalanobisMonitor().statistics(far)


def test_bad_monitor_settings_fail_naming_the_key():
    with pytest.raises(ValueError, match="study.monitor.encoding"):
        MonitorConfig(encoding="phase")
    with pytest.raises(ValueError, match="study.monitor.folds"):
        MonitorConfig(folds=1)
    with pytest.raises(ValueError, match="study.monitor.encodings"):
        MonitorConfig(encodings=["signed", "signed"])
    with pytest.raises(ValueError, match="study.n_operations"):
        Sm2Velocity(n_operations=8)


def test_goal_findings_read_the_rows_they_name():
    from hmmskill.io.results import ResultTable
    from studies.sm2.goals import goals

    class Ctx:
        results = ResultTable()

    ctx = Ctx()
    for quantity, value in (("monitor/window_auc", 0.91), ("monitor/detection_rate", 0.85),
                            ("monitor/false_alarms_per_minute", 1.2),
                            ("correction/mistakes_executed", 8),
                            ("correction/raw/mistakes_executed", 32),
                            ("correction/success_rate", 1.0),
                            ("correction/duration_ratio", 1.04)):
        ctx.results.add(quantity, value)
    goals(ctx)
    found = dict(zip(*ctx.results.to_frame()[["quantity", "reproduced"]].T.values))
    assert found["finding/monitor_sees_mistakes"] == 1
    assert found["finding/monitor_detects"] == 0  # 1.2 false alarms a minute > 1
    assert found["finding/correction_keeps_mistakes_out"] == 1  # 8 <= 0.25 * 32
    assert "finding/sluggish_removed" not in found  # its rows were not written
