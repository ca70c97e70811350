"""The SM^2 arm's compiled control steps against dm_control's env.step: the same runs, bit
for bit (recorded, replayed from another rest posture, and corrected in closed loop)."""

import dataclasses
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # no display here; nothing below renders

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hmmskill.correction import Corrector, Reference, Threshold  # noqa: E402
from hmmskill.encoding import SymbolEncoder  # noqa: E402
from hmmskill.hmm import DiscreteHMM  # noqa: E402
from hmmskill.worlds.sm2 import _compiled, arm, closed_loop, ik, operator, record  # noqa: E402

MISTAKEN = dataclasses.replace(operator.OperatorParams(), quality_mix=(0.0, 0.0, 1.0))
SLUGGISH = dataclasses.replace(operator.OperatorParams(), quality_mix=(0.0, 1.0, 0.0))


def assert_same_operation(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name, strict=True)
        else:
            assert x == y, f.name


@pytest.mark.parametrize("params,index", [(operator.OperatorParams(), 0), (SLUGGISH, 1),
                                          (MISTAKEN, 2)], ids=["mix", "sluggish", "mistaken"])
def test_a_recorded_operation_is_the_same_in_both_engines(params, index):
    reference = record.record_operation(index, params, seed=4, engine="dm_control")
    compiled = record.record_operation(index, params, seed=4, engine="compiled")
    assert_same_operation(reference, compiled)
    assert compiled.unit_height[-1] > 0.1  # the ORU was unscrewed and lifted


def test_other_gains_and_a_replay_from_another_posture_are_the_same_in_both_engines():
    world = arm.WorldParams(control_timestep=0.005, sample_rate=50.0, servo_kp=800.0)
    gains = ik.IKParams(damping=0.05, nullspace_gain=1.2, max_joint_speed=1.0)
    recorded = {engine: record.record_operation(3, seed=1, world=world, ik_params=gains,
                                                engine=engine)
                for engine in record.ENGINES}
    assert_same_operation(*recorded.values())
    rest = recorded["compiled"].rest_posture + 0.3
    replays = [record.replay_operation(recorded["compiled"], rest, world, gains, engine=engine)
               for engine in record.ENGINES]
    assert_same_operation(*replays)
    assert not np.array_equal(replays[0].joints, recorded["compiled"].joints)


def test_a_corrected_operation_is_the_same_in_both_engines():
    window, hop = 16, 8
    operations = [record.record_operation(i, seed=3) for i in range(3)]
    encoder = SymbolEncoder(window=window, hop=hop, n_levels=8, random_state=0)
    symbols = encoder.fit_transform([op.z[:, None] for op in operations])
    hmm = DiscreteHMM(4, encoder.n_symbols_, "bakis", 2, random_state=0).fit(
        symbols, n_iter=5, floor=1e-4)
    reference = Reference.from_performance(hmm, symbols[0], operations[0].commands(),
                                           operations[0].z, window, hop)
    runs = []
    for engine in record.ENGINES:
        corrector = Corrector(hmm, encoder, reference, Threshold(hmm, np.inf))
        runs.append(closed_loop.run_operation(1, corrector, "cartesian", window, hop,
                                              MISTAKEN, seed=5, engine=engine))
    assert_same_operation(runs[0].operation, runs[1].operation)
    np.testing.assert_array_equal(runs[0].operator_share, runs[1].operator_share)
    assert runs[1].substituted.any()  # the corrector took over: not the recording


def test_an_unknown_engine_is_named():
    with pytest.raises(ValueError, match="engine must be one of"):
        record.record_operation(0, engine="numba")


def test_each_engine_steps_the_arm_its_own_way(monkeypatch):
    calls = []
    make = _compiled.stepper

    def counting(env, n_controls):
        step = make(env, n_controls)
        return lambda command: calls.append(n_controls) or step(command)

    monkeypatch.setattr(_compiled, "stepper", counting)
    operation = record.record_operation(0, seed=2)
    assert len(calls) == len(operation.t)
    assert set(calls) == {arm.WorldParams().controls_per_sample}
    record.record_operation(0, seed=2, engine="dm_control")
    assert len(calls) == len(operation.t)
