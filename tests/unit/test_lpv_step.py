"""The rebuilt LPV law steps against the controller's own formulas, step by step.

The output-feedback law solves one linear system per sample (``runtime.lpv_formulas.TustinStep``)
and never forms A_K, B_K, C_K; each reference below forms them by the stacked formulas
(3.39)–(3.42) (:func:`runtime.lpv_formulas.of_controller_at`, an implementation the law does
not run) and discretizes by the bilinear rule with ``numpy.linalg.solve``, the torque of
Eq. (3.4) by the arm's numpy model.  The state-feedback law's u = H(ρ) z is checked against
F(ρ) x of :func:`runtime.lpv_formulas.sf_gain`.
"""

from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.laws.base import Measurement
from runtime.lpv_formulas import (combine, fold_matrix, of_controller_at, quasi_lpv_a,
                                  quasi_lpv_block3, sf_gain, state_feedback_form)
from runtime.lpv_plant import QuasiLPVPlant
from runtime.robots.planar_kernels import constants3

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def robot_samples(n, count, seed=0):
    rng = np.random.default_rng(seed)
    return [Measurement(*(0.04 * rng.standard_normal((5, n)))) for _ in range(count)]


def explicit_samples(law, count, seed=0):
    rng, zero, r = np.random.default_rng(seed), np.zeros(0), law.region
    return [Measurement(zero, zero, zero, zero, zero, rho=rng.uniform(r.lower, r.upper),
                        rho_dot=rng.uniform(r.rate_lower, r.rate_upper),
                        y=rng.standard_normal(law.scalings[2].size)) for _ in range(count)]


def stacked_run(law, ms):
    """Commands and final x_K of the controller formed by the stacked formulas at every sample."""
    x, out = np.zeros(law.X.shape[-1]), []
    robot = isinstance(law.plant, QuasiLPVPlant)
    for m in ms:
        if robot:
            e = m.q - m.q_ref
            y, rho, rho_dot = -e, e[law.rho_index][None], (m.qd - m.qd_ref)[law.rho_index][None]
        else:
            y, rho, rho_dot = m.y, m.rho[None], m.rho_dot[None]
        psi, dpsi = law.basis_y(rho)
        K = of_controller_at(law.plant(rho), law.basis_x.values(rho), psi, dpsi, rho_dot, law.X,
                             law.Y, *law.scalings, law.gamma, law.hat)
        AK, BK, CK, DK = K.AK[0], K.BK[0], K.CK[0], K.DK[0]
        u = CK @ x + DK @ y
        half, eye = 0.5 * law.dt * AK, np.eye(len(x))
        x = np.linalg.solve(eye - half, (eye + half) @ x + law.dt * (BK @ y))
        if robot:
            r = law.plant.robot
            u = (r.mass_matrix(m.q) @ (m.qdd_ref + u) + r.coriolis_matrix(m.q, m.qd) @ m.qd_ref
                 + r.friction_torque(m.qd) + r.gravity_torque(m.q))
        out.append(u)
    return np.array(out), x


def law_run(law, ms):
    law.reset()
    return np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)]), np.asarray(law.x_k)


@pytest.mark.parametrize("name", ["ch3_lpv_of", "ch3_lpv_of_hat"])
def test_robot_output_feedback_step_equals_the_stacked_controller(name):
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    assert law.system is not None and law.float_inputs        # the rebuilt path is the one run
    ms = robot_samples(3, 150, seed=3)
    (got, x), (want, x_want) = law_run(law, ms), stacked_run(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(x - x_want).max() <= 1e-12 * np.abs(x_want).max()
    values = [tuple(getattr(m, k).tolist() for k, _ in law.inputs) for m in ms]
    law.reset()
    floats = np.array([law.step_floats(k * law.dt, v).u for k, v in enumerate(values)])
    np.testing.assert_array_equal(floats, got)                # the loop's entry: the same step


def test_explicit_output_feedback_steps_by_the_matrices():
    """An explicit plant keeps the bilinear update of the controller matrices (the arithmetic
    the C export reproduces): lpv_wu96's step equals the stacked controller's to 1e-12."""
    law = runtime.load(ARTIFACTS / "lpv_wu96.h5")
    assert law.system is None and not law.float_inputs
    ms = explicit_samples(law, 25, seed=1)
    (got, x), (want, x_want) = law_run(law, ms), stacked_run(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(x - x_want).max() <= 1e-12 * np.abs(x_want).max()


def test_quasi_lpv_block3_equals_the_numpy_model():
    law = runtime.load(ARTIFACTS / "ch3_lpv_of.h5")
    arm = law.plant.robot
    k = constants3(arm.coupling_matrix.tolist(), arm.gravity_moments.tolist(),
                   arm.viscous_friction.tolist())
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, qd = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        want = quasi_lpv_a(arm, q, qd)[3:, 3:].ravel()
        got = np.array(quasi_lpv_block3(k, q.tolist(), qd.tolist()))
        assert np.abs(got - want).max() <= 1e-14 * np.abs(want).max()


def test_fold_matrix_maps_the_varying_weights_to_all():
    E = fold_matrix(np.array([2.0, 0.0, -0.5]), [1])          # w = [2, w1, -0.5]
    np.testing.assert_array_equal(E @ np.array([1.0, 7.0]), [1.0, 2.0, 7.0, -0.5])


@pytest.mark.parametrize("constant_H", [True, False])
def test_state_feedback_control_with_and_without_a_constant_H(constant_H):
    """The robot-derived law's H = G_z + G_x X_D does not depend on ρ (D12ᵀC1 = 0), and the
    step forms X_D alone; the same law with that shortcut removed (the stacked [X_D; H]
    product) gives the same u, and both equal F(ρ) x of sf_gain to 1e-13."""
    law = runtime.load(ARTIFACTS / "ch3_lpv_sf.h5")
    assert law._constant["constant_H"]
    if not constant_H:
        law._constant = law._constant_gain_terms(shortcut=False)
        assert not law._constant["constant_H"]
    rng = np.random.default_rng(5)
    for _ in range(30):
        x, rho = 0.05 * rng.standard_normal(6), rng.uniform(law.region.lower, law.region.upper)
        p = state_feedback_form(law.plant(rho[None]))
        F = sf_gain(p["B2"], combine(law.basis.values(rho[None]), law.X), p["C1"], p["D12"],
                    law.state_scaling)[0]
        want = F @ x
        assert np.abs(law.control(x, rho) - want).max() <= 1e-13 * np.abs(want).max()


def test_picker_gives_tuples_for_one_index_and_several():
    from runtime.laws.lpv import picker
    x = [0.5, -1.0, 2.0, 4.0]
    assert picker(np.array([2]))(x) == (2.0,)
    assert picker([3, 0])(x) == (4.0, 0.5)


@pytest.mark.parametrize("name", ["ch3_lpv_of", "ch3_lpv_of_hat"])
def test_eliminated_step_with_a_varying_X_and_a_rate_in_both_parameters(name):
    """The golden output-feedback artifacts have a constant X and ψ_i of one parameter each,
    so their step uses neither the weights w_x,k (k > 0) of the block elimination nor a
    ψ̇_i of two terms.  Here X(ρ) = X_0 (1 + 0.05 cos q2) + 0.03 sin q3 X_0 and Y gains
    0.02 sin(q2) cos(q3) Y_1: no longer the certified controller, but (3.39)–(3.42) and the
    bilinear rule still define it, and the step must equal the stacked formulas over 100
    samples (1e-12)."""
    from runtime.laws.lpv import LPVOutputFeedbackLaw
    from runtime.lpv_plant import ExpressionBasis
    base = runtime.load(ARTIFACTS / f"{name}.h5")
    names = base.basis_x.names
    bx = ExpressionBasis(["1.0", "0.05 * cos(q2)", "0.03 * sin(q3)"], names)
    by = ExpressionBasis([*(str(f) for f in base.basis_y.functions), "0.02 * sin(q2) * cos(q3)"],
                         names)
    X = np.concatenate([base.X, base.X, base.X])
    Y = np.concatenate([base.Y, base.Y[1:2]])
    law = LPVOutputFeedbackLaw(base.plant, bx, by, X, Y, *base.scalings, base.gamma, base.hat,
                               base.dt, base.region, base.torque_limit)
    assert law.system is not None and law._sizes == (2, 3)
    assert law.system.coeffs.shape[1] == 4 * 3 * 4 + 4      # w_y ⊗ w_x ⊗ w_y, 4 rate terms
    ms = robot_samples(3, 100, seed=11)
    (got, x), (want, x_want) = law_run(law, ms), stacked_run(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(x - x_want).max() <= 1e-12 * np.abs(x_want).max()


@pytest.mark.parametrize("name", ["ch3_lpv_sf", "ch3_lpv_of"])
def test_a_copied_law_steps_on_its_own_buffers(name):
    """The steps write into arrays allocated at load through fixed views; a deep copy (whose
    views would otherwise come back as unrelated arrays) is rebuilt with its own, and the
    copy and the original, stepped in turns, each give what a lone law gives."""
    import copy
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    ms = robot_samples(3, 20, seed=2)
    law.reset()
    want = [law.step(k * law.dt, m).u for k, m in enumerate(ms)]
    law.reset()
    twin = copy.deepcopy(law)
    twin.reset()
    for k, m in enumerate(ms):
        np.testing.assert_array_equal(law.step(k * law.dt, m).u, want[k])
        np.testing.assert_array_equal(twin.step(k * law.dt, m).u, want[k])
