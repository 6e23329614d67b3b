"""The float entry of the guarded step (``GuardedLaw.step_floats``) and the simulation loop
that uses it, against the Measurement path.

The reference for every figure is the same law stepped through ``GuardedLaw.step`` with a
``Measurement`` (the path every caller other than ``runtime.sim.run`` takes), or the run of a
wrapper that is not a ``GuardedLaw`` (so that ``runtime.sim.run`` takes its general loop).
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.errors import MeasurementError
from runtime.events import ActuatorFault
from runtime.laws.base import Measurement
from runtime.sim import _float_step, run
from synth.show import stored_cases
from tests.unit.unguarded import Wrapped

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
FLOAT_LAWS = ["ch2_hinf", "ch3_game_hinf", "ch3_game_mixed", "ch4_adaptive", "ch4_neural", "ch3_lpv_sf"]
#: The refusals are the guard's, shared by every law: one law of each kind of state (a list
#: x_K, none, the neural law's array of weights, the LPV box).
REFUSING_LAWS = ["ch2_hinf", "ch3_game_hinf", "ch4_neural", "ch3_lpv_sf"]


def samples(n, count, seed=0):
    rng = np.random.default_rng(seed)
    return [Measurement(*(0.04 * rng.standard_normal((5, n)))) for _ in range(count)]


def as_lists(m):
    return tuple(getattr(m, name).tolist() for name in ("q", "qd", "q_ref", "qd_ref", "qdd_ref"))


@pytest.mark.parametrize("name", FLOAT_LAWS)
def test_step_floats_equals_step_bit_for_bit(name):
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    assert law.float_inputs
    ms = samples(3, 200, seed=1)
    law.reset()
    want = [law.step(k * law.dt, m) for k, m in enumerate(ms)]
    law.reset()
    got = [law.step_floats(k * law.dt, as_lists(m)) for k, m in enumerate(ms)]
    for a, b in zip(got, want):
        assert type(a.u) is np.ndarray and np.array_equal(a.u, b.u) and a.status == b.status


@pytest.mark.parametrize("name", REFUSING_LAWS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", range(5))
def test_step_floats_refuses_a_non_finite_entry_naming_it(name, bad, field):
    law, clean = (runtime.load(ARTIFACTS / f"{name}.h5") for _ in range(2))
    ms = samples(3, 3, seed=2)
    for which in (law, clean):
        which.reset()
        which.step_floats(0.0, as_lists(ms[0]))
    values = [list(v) for v in as_lists(ms[1])]
    values[field][1] = bad
    names = ("q", "qd", "q_ref", "qd_ref", "qdd_ref")
    with pytest.raises(MeasurementError, match=rf"^{names[field]}\[1\] is "):
        law.step_floats(law.dt, tuple(values))
    # nothing was committed: the next steps (the same t is still free) equal the clean law's
    for k in (1, 2):
        a, b = (which.step_floats(k * law.dt, as_lists(ms[k])) for which in (law, clean))
        assert np.array_equal(a.u, b.u)


@pytest.mark.parametrize("t", [math.nan, -1e-3, 0.0])
def test_step_floats_refuses_time_as_step_does(t):
    law = runtime.load(ARTIFACTS / "ch2_hinf.h5")
    ms = samples(3, 2, seed=3)
    law.reset()
    if t == 0.0:
        law.step_floats(0.0, as_lists(ms[0]))           # then t = 0 does not advance
    with pytest.raises(MeasurementError, match="^t "):
        law.step_floats(t, as_lists(ms[1]))


def test_step_floats_refuses_a_non_finite_result_with_the_state_unchanged():
    law = runtime.load(ARTIFACTS / "ch2_hinf.h5")
    law.reset()
    m = samples(3, 1, seed=4)[0]
    values = list(as_lists(m))
    values[1] = [1e200, 0.0, 0.0]                        # q̇ = 1e200 overflows C(q, q̇) q̇
    state = list(law.outer.state)
    with pytest.raises(MeasurementError, match="non-finite result"):
        law.step_floats(0.0, tuple(values))
    assert law.outer.state == state


def stored(name):
    art = runtime.read_artifact(ARTIFACTS / f"{name}.h5")
    plant, cases = stored_cases(art)
    return art, plant, dict(cases)["with_disturbance"]


@pytest.mark.parametrize("name", FLOAT_LAWS)
@pytest.mark.parametrize("fault", [False, True])
def test_run_through_the_float_step_equals_the_general_loop(name, fault):
    art, plant, scenario = stored(name)
    scenario = dataclasses.replace(scenario, duration=0.5, index_horizon=0.5,
                                   faults=(ActuatorFault(1, "free", time=0.2),) if fault else ())
    law = runtime.controller_from_artifact(art)
    assert _float_step(law, plant.n) is not None
    assert _float_step(Wrapped(law), plant.n) is None
    outcomes = []
    for controller in (law, Wrapped(runtime.controller_from_artifact(art))):
        try:
            outcomes.append(run(controller, plant, scenario))
        except FloatingPointError as exc:          # the faulted LPV run leaves its rate box
            outcomes.append(str(exc))
    fast, general = outcomes
    if isinstance(fast, str):
        assert fast == general and "outside the rate bounds" in fast
        return
    for f in dataclasses.fields(fast):
        a, b = getattr(fast, f.name), getattr(general, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        elif f.name in ("logs", "indexes"):
            assert a.keys() == b.keys()
            for key in a:
                assert np.array_equal(a[key], b[key], equal_nan=True), (f.name, key)
        else:
            assert a == b, f.name
    assert np.abs(fast.q - fast.q[0]).max() > 1e-3                 # the arm moved


def test_run_refusal_through_the_float_step_ends_the_run_as_before():
    art, plant, scenario = stored("ch2_hinf")
    law = runtime.controller_from_artifact(art)
    scenario = dataclasses.replace(scenario, duration=0.05, index_horizon=0.05)

    class Refusing(type(law)):
        def advance_floats(self, t, values):
            if t >= 0.02:
                raise OverflowError("too large")
            return super().advance_floats(t, values)

    refusing = runtime.controller_from_artifact(art)
    refusing.__class__ = Refusing
    assert _float_step(refusing, plant.n) is not None
    with pytest.raises(FloatingPointError, match=r"refused the sample at t = 0\.0200 s"):
        run(refusing, plant, scenario)
