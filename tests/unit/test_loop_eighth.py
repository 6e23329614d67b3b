"""The eighth pass on the loop (issue 14): what it changed, against references it does not run.

- The 3-link inverse dynamics on nine floats (``planar_kernels.inverse3_scalars``) gives the
  bits of the sequence kernel it replaces (``model3`` then the rows of ``_torque3``) and the
  numpy ``inverse_dynamics`` to rounding; it is offered for three links only.
- The reference and the disturbance tabulated in column order (``sim._column_times``): the
  quintic equals its formula evaluated sample by sample bit for bit; the disturbance equals
  the previous tabulation (times as one column, row order) bit for bit and its formula
  sample by sample to rounding (numpy's vectorized exp and sin need not round as on a
  3-vector).
- The Chapter 2 law's float step equals its numpy ``advance`` (the arm's ``mass_matrix`` and
  ``bias_torque``, the stacked product) to rounding, and ``output_floats`` equals ``step``
  bit for bit; a non-finite torque or state from the arithmetic is still refused by the guard
  with the state unchanged.
"""

import math

import numpy as np
import pytest

import runtime
from runtime.disturbance import GaussianSine
from runtime.errors import MeasurementError
from runtime.laws.base import Measurement
from runtime.robots.planar_kernels import _torque3, constants3
from runtime.sim import _DisturbanceSamples, _ReferenceSamples
from runtime.trajectory import QuinticTrajectory
from tests.unit.test_regressor_kernel import random_arm
from tests.unit.test_sim_overhead import ARTIFACTS


@pytest.mark.parametrize("seed", range(3))
def test_inverse_scalars_equal_the_sequence_kernel_bit_for_bit_and_numpy_to_rounding(seed):
    rng = np.random.default_rng(seed)
    for _ in range(100):
        arm = random_arm(rng)
        q, qd, qdd = rng.uniform(-3, 3, (3, 3)).tolist()
        k = constants3(arm._coupling.tolist(), arm._gravity_moments.tolist(), arm._friction.tolist())
        got = arm.unchecked_inverse_scalars(*q, *qd, *qdd)
        assert got == _torque3(k, q, qd, qd, qdd) == arm.unchecked_inverse_dynamics(q, qd, qdd)
        want = arm.inverse_dynamics(np.array(q), np.array(qd), np.array(qdd))
        assert np.abs(np.array(got) - want).max() <= 1e-12 * np.abs(want).max()


def test_inverse_scalars_are_only_offered_for_three_links():
    assert random_arm(np.random.default_rng(1), n=2).unchecked_inverse_scalars is None


def test_column_order_tables_equal_the_formulas_sample_by_sample():
    h, steps = 1e-3, 700
    t = np.arange(steps + 1) * h
    quintic = QuinticTrajectory([0.1, -0.4, 0.7], [1.2, 0.3, -0.5], [0.5, 0.6, 0.65])
    table = _ReferenceSamples(quintic, t)
    for k in range(steps + 1):
        want = quintic(t[k])
        assert table.row(k) == tuple(x.tolist() for x in want)
        assert all(np.array_equal(a[k], b) for a, b in zip(table.table, want))
    q_ref, qd_ref = table.tables()
    assert q_ref.flags.c_contiguous and qd_ref.flags.c_contiguous
    for amplitude in ([0.02, -0.01, 0.005], [0.03]):
        shape = GaussianSine(amplitude, [10.0, 7.5, 5.0], 0.3, [0.2, 0.25, 0.3])
        stages = _DisturbanceSamples(shape, t, h, 3).tabulated(steps + 1)
        for stage, times in zip(stages, (t, t + 0.5 * h, t + h)):
            # the rows of the previous tabulation (times as one column), bit for bit ...
            assert stage == np.broadcast_to(shape(times[:, None]), (steps + 1, 3)).tolist()
            for k in range(0, steps + 1, 7):        # ... and the formula sample by sample
                want = np.broadcast_to(shape(times[k]), (3,))
                assert np.abs(np.array(stage[k]) - want).max() <= 1e-15 * np.abs(want).max()


def chapter2_law():
    return runtime.controller_from_artifact(runtime.read_artifact(ARTIFACTS / "ch2_hinf.h5"))


def test_the_float_step_equals_the_numpy_law_to_rounding_and_step_bit_for_bit():
    law, reference, checked = chapter2_law(), chapter2_law(), chapter2_law()
    reference.float_inputs = False                 # its numpy advance: mass_matrix, bias_torque
    rng = np.random.default_rng(3)
    for k in range(60):
        m = Measurement(*(0.3 * rng.standard_normal((5, 3))))
        u, _ = law.output_floats(k * law.dt, tuple(x.tolist() for x in (m.q, m.qd, m.q_ref, m.qd_ref, m.qdd_ref)))
        want = reference.step(k * law.dt, m).u
        assert checked.step(k * law.dt, m).u.tolist() == u
        assert np.abs(np.array(u) - want).max() <= 1e-12 * np.abs(want).max()
        assert np.abs(np.array(law.outer.state) - reference.outer.state).max() <= \
            1e-12 * np.abs(reference.outer.state).max()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("field, value", [("qd", 1e200), ("qd", 1e155)])
def test_an_overflowing_sample_is_refused_with_the_state_unchanged(field, value):
    """q̇² overflows in C(q, q̇) q̇ (inf, or inf − inf = NaN): refused, nothing committed."""
    law = chapter2_law()
    values = {name: [0.1, -0.2, 0.3] for name in ("q", "qd", "q_ref", "qd_ref", "qdd_ref")}
    law.output_floats(0.0, tuple(values.values()))
    state = list(law.outer.state)
    values[field] = [value, value, -value]
    with pytest.raises(MeasurementError, match="non-finite result"):
        law.output_floats(law.dt, tuple(values.values()))
    assert law.outer.state == state and law._previous_t == 0.0
    assert all(map(math.isfinite, law.output_floats(law.dt, tuple([0.0] * 3 for _ in range(5)))[0]))


def test_output_finite_floats_equals_output_floats_and_checks_the_time():
    law, other = chapter2_law(), chapter2_law()
    rng = np.random.default_rng(4)
    for k in range(50):
        values = tuple((0.3 * rng.standard_normal((5, 3))).tolist())
        assert law.output_finite_floats(k * law.dt, values) == other.output_floats(k * law.dt, values)
        assert law.outer.state == other.outer.state
    for t in (law.dt, math.nan, -1.0):                  # not after the previous sample, not finite
        with pytest.raises(MeasurementError) as finite:
            law.output_finite_floats(t, values)
        with pytest.raises(MeasurementError) as checked:
            other.output_floats(t, values)
        assert str(finite.value) == str(checked.value)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_reference_that_overflows_is_refused_by_the_law_in_the_event_free_loop():
    """q_f − q_0 overflows to −inf: the table is not finite, the law is stepped with its check
    of the entries (``output_floats``) and refuses the first sample naming q_ref[0]."""
    import dataclasses
    from runtime.sim import run
    from synth.show import stored_cases
    art = runtime.read_artifact(ARTIFACTS / "ch2_hinf.h5")
    plant, cases = stored_cases(art)
    scenario = dataclasses.replace(dict(cases)["with_disturbance"], duration=0.05, index_horizon=0.05,
                                   reference=QuinticTrajectory([1e308] * 3, [-1e308] * 3, [1.0] * 3))
    with pytest.raises(FloatingPointError, match=r"refused the sample at t = 0\.0000 s: q_ref\[0\] is nan"):
        run(runtime.controller_from_artifact(art), plant, scenario)


def test_the_float_step_equals_the_previous_float_step_bit_for_bit():
    """Against the law's float step at 866b92c (``previous_sim.previous_float_advance``): the
    packed buffers, the product into a buffer and the nine-float inverse dynamics give the
    same bits, torque and next state, over a closed-loop-like sequence of samples."""
    import sys
    sys.path.insert(0, str(ARTIFACTS.parent / "benchmarks"))
    from previous_sim import previous_float_advance
    law = chapter2_law()
    rng = np.random.default_rng(7)
    for k in range(300):
        values = tuple((rng.choice([1e-3, 1.0, 30.0]) * rng.standard_normal((5, 3))).tolist())
        want = previous_float_advance(law, values)
        u, _ = law.output_floats(k * law.dt, values)
        assert u == want.u and law.outer.state == want.state
