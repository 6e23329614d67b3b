"""The 3-link forward kernel on nine floats and the RK4 step that calls it: the same bits as
M and b of ``model3`` solved by ``solve3`` (the sequence kernel they replace) and as
the written-out step of ``_step3``, and equal to the arm's numpy dynamics (LU solve) to
rounding.  The step with the kernel written into its stages (``unchecked_rk4_step3``) gives
the bits of both steps, and the logged disturbance (its tabulated array kept) those of the
rows it replaces."""

import math

import numpy as np
import pytest

from runtime.integration import _step3, rk4_step3_scalars
from runtime.robots import PlanarArm
from runtime.robots.planar_kernels import constants3, model3, solve3
from tests.unit.test_regressor_kernel import random_arm



def model_then_ldl(arm, q, qd, tau):
    """q̈ from model3's M and b, then M x = τ − b by ``solve3`` (the sequence kernel the
    scalar one replaces)."""
    k = constants3(arm._coupling.tolist(), arm._gravity_moments.tolist(), arm._friction.tolist())
    M11, M12, M13, M22, M23, M33, b1, b2, b3 = model3(k, q, qd)
    return solve3(M11, M12, M13, M22, M23, M33, tau[0] - b1, tau[1] - b2, tau[2] - b3)


@pytest.mark.parametrize("seed", range(3))
def test_scalar_kernel_equals_model_and_solve_bit_for_bit_and_numpy_to_rounding(seed):
    rng = np.random.default_rng(seed)
    for _ in range(100):
        arm = random_arm(rng)
        q, qd, tau = rng.uniform(-3, 3, (3, 3)).tolist()
        got = arm.unchecked_forward_scalars(*q, *qd, *tau)
        assert list(got) == arm.unchecked_forward_dynamics(q, qd, tau) == model_then_ldl(arm, q, qd, tau)
        want = arm.forward_dynamics(np.array(q), np.array(qd), np.array(tau))
        assert np.abs(np.array(got) - want).max() <= 1e-12 * np.abs(want).max()


def test_scalar_kernel_is_only_offered_for_three_links():
    rng = np.random.default_rng(1)
    arm = PlanarArm(rng.uniform(0.2, 2, 2), rng.uniform(0.1, 0.5, 2), [0.05, 0.04],
                    rng.uniform(1e-3, 1e-2, 2))
    assert arm.unchecked_forward_scalars is None


@pytest.mark.parametrize("seed", range(3))
def test_fused_step_equals_the_written_out_step_bit_for_bit(seed):
    rng = np.random.default_rng(10 + seed)
    for _ in range(100):
        arm = random_arm(rng)
        fused = rk4_step3_scalars(arm.unchecked_forward_scalars)
        args = rng.normal(size=(6, 3)).tolist()           # q, qd, u, d0, dm, d1
        h = float(rng.uniform(1e-4, 1e-2))
        want = _step3(arm.unchecked_forward_dynamics, h, *args)
        assert fused(arm.unchecked_forward_dynamics, h, *args) == want
        assert want[2] is True


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_a_non_finite_state_takes_the_fallback_step(bad):
    arm = random_arm(np.random.default_rng(5))
    if math.isinf(bad):                          # math.cos refuses inf (NaN passes through)
        with pytest.raises(ValueError):
            arm.unchecked_forward_scalars(0.1, bad, 0.2, *[0.0] * 6)
    fused = rk4_step3_scalars(arm.unchecked_forward_scalars)
    args = [[0.1, bad, 0.2], [0.3, 0.1, -0.2], [0.01, 0.0, 0.02], [0.0] * 3, [0.0] * 3, [0.0] * 3]
    got = fused(arm.unchecked_forward_dynamics, 1e-3, *args)
    want = _step3(arm.unchecked_forward_dynamics, 1e-3, *args)
    np.testing.assert_array_equal(np.array(got[:2]), np.array(want[:2]))
    assert got[2] is want[2] is False


# ------------------------------------------------ the kernel written into the step (rk4_forward3)


@pytest.mark.parametrize("seed", range(3))
def test_inline_step_equals_the_step_over_the_kernel_bit_for_bit(seed):
    """``unchecked_rk4_step3`` (the kernel's body in each stage) against
    ``rk4_step3_scalars`` over the nine-float kernel and ``_step3`` over the sequence kernel:
    the same floats, over random arms, states of three magnitudes, torques and steps."""
    rng = np.random.default_rng(20 + seed)
    for _ in range(100):
        arm = random_arm(rng)
        scale = float(rng.choice([1e-3, 1.0, 30.0]))
        args = (scale * rng.normal(size=(6, 3))).tolist()      # q, qd, u, d0, dm, d1
        h = float(rng.uniform(1e-4, 1e-2))
        want = rk4_step3_scalars(arm.unchecked_forward_scalars)(arm.unchecked_forward_dynamics, h, *args)
        got = arm.unchecked_rk4_step3(arm.unchecked_forward_dynamics, h, *args)
        assert got == want == _step3(arm.unchecked_forward_dynamics, h, *args)
        assert [x.hex() for x in got[0] + got[1]] == [x.hex() for x in want[0] + want[1]]


def test_inline_step_follows_a_trajectory_bit_for_bit():
    """2 000 chained steps of an arm under a varying torque from rest: every state of the
    inline step is the kernel step's, so no difference can build up along a run."""
    rng = np.random.default_rng(3)
    arm = PlanarArm([1.0, 0.8, 0.6], [0.3, 0.25, 0.2], [0.05, 0.04, 0.03], [5e-3, 4e-3, 3e-3],
                    gravity=0.0, payload=0.1)
    fused = rk4_step3_scalars(arm.unchecked_forward_scalars)
    q, qd = [0.1, -0.4, 0.7], [0.0, 0.0, 0.0]
    a = (q, qd)
    zero = [0.0] * 3
    for k in range(2000):
        u = (0.2 * np.sin(1e-3 * k * np.array([1.0, 2.0, 3.0]))).tolist()
        want = fused(arm.unchecked_forward_dynamics, 1e-3, *a, u, zero, zero, zero)
        got = arm.unchecked_rk4_step3(arm.unchecked_forward_dynamics, 1e-3, *a, u, zero, zero, zero)
        assert got == want
        a = got[:2]
    assert np.abs(np.array(a[1])).max() > 0.05          # the arm moved


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_inline_step_takes_the_fallback_step_on_a_non_finite_state(bad):
    arm = random_arm(np.random.default_rng(6))
    for position in range(3):
        q = [0.1, -0.3, 0.2]
        q[position] = bad
        args = [q, [0.3, 0.1, -0.2], [0.01, 0.0, 0.02], [0.0] * 3, [0.0] * 3, [0.0] * 3]
        got = arm.unchecked_rk4_step3(arm.unchecked_forward_dynamics, 1e-3, *args)
        want = _step3(arm.unchecked_forward_dynamics, 1e-3, *args)
        np.testing.assert_array_equal(np.array(got[:2]), np.array(want[:2]))
        assert got[2] is want[2] is False


def test_inline_step_is_only_offered_for_three_links():
    rng = np.random.default_rng(1)
    arm = PlanarArm(rng.uniform(0.2, 2, 2), rng.uniform(0.1, 0.5, 2), [0.05, 0.04],
                    rng.uniform(1e-3, 1e-2, 2))
    assert arm.unchecked_rk4_step3 is None



def test_inline_step_reports_a_large_finite_state_finite():
    """A state of entries near the largest float (whose partial sums stay finite, as the
    kernel's φ = L q must) is reported finite, with the floats of ``_step3``."""
    arm = PlanarArm([1.0, 0.8, 0.6], [0.3, 0.25, 0.2], [0.05, 0.04, 0.03], [5e-3, 4e-3, 3e-3],
                    gravity=0.0, payload=0.1)
    zero = [0.0] * 3
    step = arm.unchecked_rk4_step3
    for q in ([1.7e308, 0.09e308, -1.0e308], [-1.7e308, -0.09e308, 1.7e308]):
        got = step(arm.unchecked_forward_dynamics, 1e-3, q, zero, zero, zero, zero, zero)
        want = _step3(arm.unchecked_forward_dynamics, 1e-3, q, zero, zero, zero, zero, zero)
        assert got[:2] == want[:2] and abs(got[0][0]) > 1e308
        assert got[2] is want[2] is True


def test_the_logged_disturbance_is_its_tabulated_rows_bit_for_bit():
    """``_DisturbanceSamples.log`` (the stage-start array kept) against the rows the loop
    logs converted by ``_table`` (as before) and the formula at each sample (to rounding,
    numpy's vectorized exp and sin): the same floats, C-ordered; without a disturbance
    (nothing tabulated) the rows are converted."""
    from runtime.disturbance import GaussianSine
    from runtime.sim import _DisturbanceSamples, _table
    h, steps = 1e-3, 400
    t = np.arange(steps + 1) * h
    for amplitude in ([0.02, -0.01, 0.005], [0.03]):
        shape = GaussianSine(amplitude, [10.0, 7.5, 5.0], 0.3, [0.2, 0.25, 0.3])
        samples = _DisturbanceSamples(shape, t, h, 3)
        rows = samples.tabulated(steps + 1)[0]
        got = samples.log(rows, 3)
        assert got.flags.c_contiguous and got.shape == (steps + 1, 3)
        assert got.tobytes() == _table(rows, 3).tobytes()
        want = np.array([np.broadcast_to(shape(x), (3,)) for x in t])
        assert np.abs(got - want).max() <= 1e-15 * np.abs(want).max()
    quiet = _DisturbanceSamples(None, t, h, 3)
    assert np.array_equal(quiet.log(quiet.tabulated(steps + 1)[0], 3), np.zeros((steps + 1, 3)))
