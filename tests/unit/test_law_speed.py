"""The fast online laws against their plain formulas, step by step, to 1e-12.

Each reference below is the law's equations written out directly with numpy (the form the
laws had before their arithmetic was stacked and compiled), run over the same sequence of
samples from a reset.
"""

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.laws.base import JOINT_FIELDS, Measurement, all_finite

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def samples(n, count, seed=0):
    rng = np.random.default_rng(seed)
    return [Measurement(*(0.04 * rng.standard_normal((5, n)))) for _ in range(count)]


def plain_computed_torque(law, ms):
    """Eqs. (2.3)-(2.4): τ = M̂ (q̈^d + K_p e + K_d ė − (C x + D y)) + b̂, x⁺ = A x + B y."""
    o, robot = law.outer, law.robot
    x = np.zeros(o.A.shape[0])
    out = []
    for m in ms:
        e, ed = m.q_ref - m.q, m.qd_ref - m.qd
        y = law.output_scale * e
        u = o.C @ x + o.D @ y
        x = o.A @ x + o.B @ y
        a = m.qdd_ref + law.Kp @ e + law.Kd @ ed - u
        out.append(robot.mass_matrix(m.q) @ a + robot.bias_torque(m.q, m.qd))
    return np.array(out), x


@pytest.mark.parametrize("name", ["ch2_hinf", "ch2_h2"])
def test_computed_torque_law_equals_its_formula(name):
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    ms = samples(3, 300)
    law.reset()
    got = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    want, x = plain_computed_torque(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(law.outer.state - x).max() <= 1e-12 * max(1.0, np.abs(x).max())


def test_all_finite_against_isfinite():
    rng = np.random.default_rng(3)
    for size in (0, 1, 3, 15, 40):
        x = rng.standard_normal(size) * 1e300
        assert all_finite(x) == bool(np.all(np.isfinite(x)))
        for bad in (np.inf, -np.inf, np.nan):
            if size:
                y = x.copy()
                y[rng.integers(size)] = bad
                assert not all_finite(y)
    assert all_finite(np.array([1.7e308, 1.7e308]))          # the sum would overflow, 0·x does not
    assert not all_finite(np.array([[1.0, np.nan]])[0])


def plain_robot_torque(robot, m, u):
    """Eq. (3.4): τ = M0 (q̈^d + u) + C0(q, q̇) q̇^d + F0(q̇) + G0(q)."""
    return (robot.mass_matrix(m.q) @ (m.qdd_ref + u) + robot.coriolis_matrix(m.q, m.qd) @ m.qd_ref
            + robot.friction_torque(m.qd) + robot.gravity_torque(m.q))


def test_lpv_state_feedback_law_equals_its_formula():
    from runtime.lpv_formulas import combine, sf_gain, state_feedback_form
    law = runtime.load(ARTIFACTS / "ch3_lpv_sf.h5")
    assert law._constant is not None                          # the fast path is the one tested
    robot = law.plant.robot
    for m in samples(3, 50, seed=1):
        x = np.concatenate([m.q - m.q_ref, m.qd - m.qd_ref])
        rho = x[law.rho_index][None]
        p = state_feedback_form(law.plant(rho))
        F = sf_gain(p["B2"], combine(law.basis.values(rho), law.X), p["C1"], p["D12"],
                    law.state_scaling)[0]
        want = plain_robot_torque(robot, m, F @ x)
        got = law.step(0.0, m).u
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


@pytest.mark.parametrize("name", ["ch3_lpv_of", "ch3_lpv_of_hat"])
def test_lpv_output_feedback_law_equals_tree_evaluation(name):
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    ms = samples(3, 100, seed=2)
    law.reset()
    got = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    # The reference: the controller matrices (of_controller_point) and their bilinear update,
    # every point expression evaluated by its tree (Expr.evaluate).
    law.system, law.float_inputs = None, False
    for points in (law.phi, law.psi_dpsi):
        points._index = []                                    # at() then returns the constants
        varying = points.varying
        points.at = lambda rho, p=points, v=varying: _tree_values(p, v, rho)
    law.reset()
    want = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


def _tree_values(points, varying, rho):
    env = {name: rho[j:j + 1] for j, name in enumerate(points.names)}
    out = points.constant.copy()
    for i, e in varying:
        out[i] = e.evaluate(env)[0]
    return out


def plain_game(law, ms):
    """Eqs. (3.7)-(3.8) and (3.14) in matrix form: τ = M0 (q̈_r + T12⁻¹ M0⁻¹(u* − C0 s)) + b0."""
    tr, arm, out = law.transform, law.nominal, []
    for m in ms:
        e, ed = m.q - m.q_ref, m.qd - m.qd_ref
        s = tr.T11 @ e + tr.T12 @ ed
        u = -law.R_inv @ s
        M, C = arm.mass_matrix(m.q), arm.coriolis_matrix(m.q, m.qd)
        qdd_r = m.qdd_ref - np.linalg.solve(tr.T12, tr.T11) @ ed
        out.append(M @ (qdd_r + np.linalg.solve(tr.T12, np.linalg.solve(M, u - C @ s)))
                   + arm.bias_torque(m.q, m.qd))
    return np.array(out)


@pytest.mark.parametrize("name", ["ch3_game_hinf", "ch3_game_mixed"])
def test_game_law_equals_its_formula(name):
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    ms = samples(3, 300, seed=5)
    law.reset()
    got = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    want = plain_game(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


class _NumpyArm:
    """The arm seen without its float kernels: the laws then take their numpy formulas."""

    def __init__(self, arm):
        self._arm, self.n = arm, arm.n

    def __getattr__(self, name):
        if name.startswith("unchecked"):
            raise AttributeError(name)
        return getattr(self._arm, name)


@pytest.mark.parametrize("name", ["ch4_neural", "ch3_game_hinf", "ch3_game_mixed"])
def test_float_path_equals_numpy_model_path(name):
    """f0 of Eq. (4.3) by the torque kernel (neural), Eqs. (3.7)-(3.8) in the commuting and
    the general float form (game) against the same law on the numpy model terms."""
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    plain = copy.copy(law)
    plain.nominal = _NumpyArm(law.nominal)
    if hasattr(plain, "_setup_floats"):
        plain._setup_floats()
    assert law.float_inputs or name == "ch4_neural"
    assert not getattr(plain, "float_inputs", False)
    ms = samples(3, 200, seed=7)
    for which in (law, plain):
        which.reset()
    got = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    want = np.array([plain.step(k * law.dt, m).u for k, m in enumerate(ms)])
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


def test_finite_floats_and_all_finite_on_lists():
    from runtime.laws.base import finite_floats
    rng = np.random.default_rng(4)
    for size in (0, 1, 3, 12):
        x = (rng.standard_normal(size) * 1e307).tolist()
        assert finite_floats(x) and all_finite(x)
        for bad in (np.inf, -np.inf, np.nan):
            if size:
                y = list(x)
                y[rng.integers(size)] = bad
                assert not finite_floats(y) and not all_finite(y)
    assert finite_floats([1.7e308, 1.7e308, -1.7e308])       # the sum overflows, no entry does
    assert not finite_floats([np.inf, -np.inf])               # the sum is NaN


def test_region_contains_agrees_with_admit():
    law = runtime.load(ARTIFACTS / "ch3_lpv_sf.h5")
    region = law.region
    rng = np.random.default_rng(9)
    for _ in range(400):
        rho, rate = rng.uniform(-0.8, 0.8, 2), rng.uniform(-1.2, 1.2, 2)
        known = rng.integers(0, 2, 2).astype(bool)
        clamping = dataclasses.replace(region, clamp=True)
        inside = not clamping.admit(rho, rate, known)[2]
        assert region.contains(rho.tolist(), rate.tolist(), tuple(known.tolist())) == inside
    assert region.contains(region.lower.tolist()) and region.contains(region.upper.tolist())



def plain_adaptive(law, ms):
    """Eqs. (4.6)-(4.7) with numpy: τ = Y (θ0 + θ̂) − T12⁻¹R⁻¹ s, θ̂ ← clip(θ̂ + dt Proj[Φ])."""
    from runtime.laws.adaptive import clip_to_ball, projection
    tr, arm, out = law.transform, law.nominal, []
    theta = law.theta0.copy()
    for m in ms:
        e, ed = m.q - m.q_ref, m.qd - m.qd_ref
        s = tr.T11 @ e + tr.T12 @ ed
        Y = arm.regressor(m.q, m.qd, m.qd_ref - tr.lam @ e, m.qdd_ref - tr.lam @ ed)
        out.append(Y @ (law.theta_nominal + theta) - law.feedback @ s)
        phi = -law.S_inv @ (Y.T @ (tr.T12 @ s))
        theta = clip_to_ball(theta + law.dt * projection(theta, phi, law.M_theta, law.delta),
                             law.M_theta + law.delta)
    return np.array(out), theta


def plain_neural(law, ms):
    """Eqs. (4.8)-(4.12) with numpy: τ = f0 + ΞΘ − T12⁻¹R⁻¹ s − T12⁻¹ c‖x̃‖ sgn(s),
    Θ ← clip(Θ + dt Proj[−Z⁻¹ ΞᵀT12 s]), f0 from the model matrices."""
    from runtime.laws.adaptive import clip_to_ball, projection
    tr, arm, layers, out = law.transform, law.nominal, law.layers, []
    n, p = arm.n, layers.neurons
    theta = law.theta0.copy()
    for m in ms:
        e, ed = m.q - m.q_ref, m.qd - m.qd_ref
        s = tr.T11 @ e + tr.T12 @ ed
        qd_r, qdd_r = m.qd_ref - tr.lam @ e, m.qdd_ref - tr.lam @ ed
        x_e = np.concatenate((m.qdd_ref, m.qd_ref, m.q_ref, m.qd, m.q))
        zeta = np.tanh(np.einsum("kij,j->ki", layers.weights, x_e) + layers.biases)
        f0 = (arm.mass_matrix(m.q) @ qdd_r + arm.coriolis_matrix(m.q, m.qd) @ qd_r
              + arm.friction_torque(m.qd) + arm.gravity_torque(m.q))
        xi = np.zeros((n, n * p))
        for k in range(n):
            xi[k, k * p:(k + 1) * p] = zeta[k]
        bound = law.vsc_gain * np.linalg.norm(np.concatenate((e, ed)))
        out.append(f0 + xi @ theta - law.feedback @ s - bound * tr.T12_inv @ np.sign(s))
        phi = -law.Z_inv @ (xi.T @ (tr.T12 @ s))
        theta = clip_to_ball(theta + law.dt * projection(theta, phi, law.M_theta, law.delta),
                             law.M_theta + law.delta)
    return np.array(out), theta


def _stepped_from_reset(law, ms, entry):
    """The commands of ``law`` from a reset over ``ms`` with the joint errors scaled by 10
    (large enough for the estimate to move), through ``step`` or ``step_floats``."""
    for m in ms:
        m.q[:] *= 10
        m.qd[:] *= 10
    law.reset()
    if entry == "step":
        return np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    return np.array([law.step_floats(k * law.dt, tuple(getattr(m, f).tolist()
                                                        for f in JOINT_FIELDS)).u
                     for k, m in enumerate(ms)])


@pytest.mark.parametrize("name, plain, attribute", [
    ("ch4_adaptive", plain_adaptive, "theta_hat"), ("ch4_neural", plain_neural, "theta")])
@pytest.mark.parametrize("entry", ["step", "step_floats"])
def test_adaptive_laws_equal_their_formulas(name, plain, attribute, entry):
    """The float path of the Chapter 4 laws (``float_inputs``) against Eqs. (4.6)-(4.12) in
    numpy over 300 steps from a reset, with the region small enough that the projection and
    the radial clip act: torques and the final estimate to 1e-12."""
    law = runtime.load(ARTIFACTS / f"{name}.h5")
    assert law.float_inputs
    law.M_theta, law.delta = 2e-9, 1e-9
    ms = samples(3, 300, seed=11)
    got = _stepped_from_reset(law, ms, entry)
    want, theta = plain(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    estimate = getattr(law, attribute)
    assert np.abs(estimate - theta).max() <= 1e-12 * np.abs(theta).max()
    assert estimate @ estimate > law.M_theta                  # the projection did act


def test_computed_torque_law_of_two_links_equals_its_formula():
    """The float path for n ≠ 3 (the errors by map) against Eqs. (2.3)-(2.4) with numpy."""
    from runtime.laws.lti import ComputedTorqueLaw, DiscreteLTI
    from runtime.robots import PlanarArm
    rng = np.random.default_rng(12)
    arm = PlanarArm([1.0, 0.7], [0.4, 0.3], [0.2, 0.15], [0.02, 0.01], viscous_friction=0.1,
                    gravity=9.81)
    outer = DiscreteLTI(0.5 * np.eye(4) + 0.1 * rng.standard_normal((4, 4)),
                        rng.standard_normal((4, 2)), rng.standard_normal((2, 4)),
                        rng.standard_normal((2, 2)), 1e-3)
    law = ComputedTorqueLaw(arm, np.diag([30.0, 20.0]), np.diag([8.0, 6.0]), 7.0, outer)
    assert law.float_inputs
    ms = samples(2, 100, seed=13)
    law.reset()
    got = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    want, x = plain_computed_torque(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(np.array(law.outer.state) - x).max() <= 1e-12 * np.abs(x).max()


@pytest.mark.parametrize("Z", ["diagonal", "full"])
def test_neural_float_path_with_other_layers_and_Z_equals_its_formula(Z):
    """The 3-joint float path of the neural law with random hidden layers (not the book's
    shared ψ) and an adaptation weight Z that is diagonal with unequal entries (the network
    sums e_k of ΘᵀΦ) or full (−Z⁻¹ by one product) against Eqs. (4.8)-(4.12) in numpy, the
    projection and the clip acting: torques and the final Θ to 1e-12."""
    from runtime.artifact import read_artifact
    from runtime.laws.game import stored_design
    from runtime.laws.neural import HiddenLayers, NeuralHinfLaw
    from runtime.layouts import LAYOUTS
    design = stored_design(read_artifact(ARTIFACTS / "ch4_neural.h5"), LAYOUTS["neural_hinf"])
    rng = np.random.default_rng(17)
    n, p = 3, 5
    layers = HiddenLayers(rng.standard_normal((n, p, 5 * n)), rng.uniform(-1, 1, (n, p)))
    if Z == "diagonal":
        weight = np.diag(rng.uniform(0.5, 20.0, n * p))
    else:
        G = rng.standard_normal((n * p, n * p))
        weight = G @ G.T + n * p * np.eye(n * p)
    law = NeuralHinfLaw(design.robot, design.T0, design.R, weight, 2e-9, 1e-9, design.dt,
                        layers=layers, vsc_gain=1.5)
    assert law.float_inputs and (law._Z_diagonal is None) == (Z == "full")
    ms = samples(3, 300, seed=19)
    for m in ms:
        m.q[:] *= 10
        m.qd[:] *= 10
    law.reset()
    got = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    want, theta = plain_neural(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(law.theta - theta).max() <= 1e-12 * np.abs(theta).max()
    assert law.theta @ law.theta > law.M_theta


def _neural_variant(layers=None, T0=None, R=None, Z=10.0):
    """A 3-joint neural law on the ``ch4_neural`` design with other hidden layers or gains."""
    from runtime.artifact import read_artifact
    from runtime.laws.game import stored_design
    from runtime.laws.neural import NeuralHinfLaw
    from runtime.layouts import LAYOUTS
    design = stored_design(read_artifact(ARTIFACTS / "ch4_neural.h5"), LAYOUTS["neural_hinf"])
    return NeuralHinfLaw(design.robot, design.T0 if T0 is None else T0,
                         design.R if R is None else R, Z, 2e-9, 1e-9, design.dt, layers=layers,
                         vsc_gain=1.5)


@pytest.mark.parametrize("variant", ["book", "random layers", "coupled gains", "shared weights"])
@pytest.mark.parametrize("entry", ["step", "step_floats"])
def test_neural_written_paths_equal_their_formula(variant, entry):
    """The two written-out paths of the neural law for 3 networks of 7 neurons and Z = z I:
    the book's (diagonal gains, ψ of Eq. (4.11) shared by the networks: ``_advance_book``)
    and the block product (``_advance21``) for random hidden layers, for T11, T12, R that
    couple the joints, and for a hidden layer that every neuron shares but whose weights are
    not the book's ±1; each against Eqs. (4.8)-(4.12) in numpy with the projection and the
    clip acting, torques and the final Θ to 1e-12."""
    from runtime.laws.neural import HiddenLayers, book_hidden_layers
    rng = np.random.default_rng(23)
    layers, T0, R = None, None, None
    if variant == "random layers":
        layers = HiddenLayers(rng.standard_normal((3, 7, 15)), rng.uniform(-1, 1, (3, 7)))
    elif variant == "coupled gains":
        T0 = np.eye(6)
        T0[3:, :3] = 30 * np.eye(3) + 3 * rng.standard_normal((3, 3))
        T0[3:, 3:] = 30 * np.eye(3) + 3 * rng.standard_normal((3, 3))
        G = rng.standard_normal((3, 3))
        R = G @ G.T + 3 * np.eye(3)
    elif variant == "shared weights":
        book = book_hidden_layers(3)
        layers = HiddenLayers(0.5 * book.weights, book.biases)
    law = _neural_variant(layers, T0, R)
    assert law._written and law._book == (variant == "book")
    ms = samples(3, 300, seed=29)
    got = _stepped_from_reset(law, ms, entry)
    want, theta = plain_neural(law, ms)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(law.theta - theta).max() <= 1e-12 * np.abs(theta).max()
    assert law.theta @ law.theta > law.M_theta                 # the projection acted
    assert np.isclose(law.theta @ law.theta, law.M_theta + law.delta, rtol=1e-12)   # the clip


def test_neural_book_path_refuses_as_the_guard_does():
    """A sample whose q̇ overflows the model (the arm's kernel falls back to numpy, which
    gives inf) is refused on the book's path with Θ and the time unchanged."""
    from runtime.errors import MeasurementError
    law = _neural_variant()
    assert law._book
    ms = samples(3, 3, seed=31)
    law.reset()
    law.step(0.0, ms[0])
    before = law.theta
    bad = dataclasses.replace(ms[1], qd=np.array([1e200, 0.0, 0.0]))
    with pytest.raises(MeasurementError, match="non-finite"):
        law.step(law.dt, bad)
    assert np.array_equal(law.theta, before)
    law.step(law.dt, ms[1])                                     # the same time is accepted


def test_neural_reused_norm_is_the_committed_thetas_own():
    """ΘᵀΘ carried from one written-out step to the next (``_norm2_of``) is the committed Θ's
    own sum, bit for bit, and is not used for a Θ the law did not just give: after a refused
    sample, a reset or a Θ committed from outside, the commands equal a law that sums ΘᵀΘ at
    every step (the carried value dropped before each step), bit for bit.  The region (M_θ,
    δ) is one where Θ crosses M_θ without reaching the ball, so the carried value decides
    the projection (4.7) on some steps."""
    from runtime.errors import MeasurementError
    law, plain = _neural_variant(), _neural_variant()
    law.M_theta = plain.M_theta = 1e-3
    law.delta = plain.delta = 0.1
    ms = samples(3, 160, seed=37)
    for m in ms:
        m.q[:] *= 10
        m.qd[:] *= 10
    bad = dataclasses.replace(ms[0], qd=np.array([1e200, 0.0, 0.0]))
    for each in (law, plain):
        each.reset()
    reused = beyond = 0
    swapped = False
    for k, m in enumerate(ms):
        t = k * law.dt
        if k in (40, 100):
            for each in (law, plain):
                with pytest.raises(MeasurementError):
                    each.step(t, bad)
        if k >= 60 and not swapped and law._norm2_of is not None:   # a Θ from outside,
            swapped = True                                  # while a carried value is held
            outside = (0.5 * law.theta).tolist()
            for each in (law, plain):
                each.commit(list(outside))
        known = law._norm2_of
        if known is not None and known[0] is law._weights:
            assert known[1] == sum(x * x for x in law._weights)    # the same order of terms
            reused += 1
            beyond += known[1] > law.M_theta
        plain._norm2_of = None
        assert np.array_equal(law.step(t, m).u, plain.step(t, m).u)
    assert law._weights == plain._weights
    assert swapped and reused >= 10 and beyond >= 5     # carried, and deciding (4.7)
    # Read only for the very list it was summed from: a wrong value held for the committed
    # list changes the step where (4.7) bends it, the same wrong value held for an equal copy
    # does not.
    decided = False
    for m in ms:
        values = tuple(getattr(m, f).tolist() for f in JOINT_FIELDS)
        law._norm2_of = None
        honest = law.advance_floats(0.0, values).state
        law._norm2_of = (law._weights, 123.0)
        used = law.advance_floats(0.0, values).state
        law._norm2_of = (list(law._weights), 123.0)
        assert law.advance_floats(0.0, values).state == honest
        decided |= used != honest
    assert decided


def plain_phase_neural_update(law, m, x, Y, s):
    """Eq. (5.29) with numpy, the form of the law before its networks ran on floats: ζ from
    the hidden layers' weights and biases, Ξ formed, τ = Ȳθ0 + ΞΘ − σT12⁻¹(R⁻¹s + k sgn s),
    Θ ← clip(Θ + dt Proj[−σZ⁻¹ΞᵀT12 s])."""
    from runtime.laws.adaptive import clip_to_ball, projection
    c, layers, tr = law.controlled, law.layers, law.transform
    x_e = np.concatenate((x["qdd_d"], x["qd_d"], x["q_d"], x["qd"][c], m.q[c]))
    zeta = np.tanh(np.einsum("kij,j->ki", layers.weights, x_e) + layers.biases)
    n_c, p = zeta.shape
    xi = np.zeros((n_c, n_c * p))
    for k in range(n_c):
        xi[k, k * p:(k + 1) * p] = zeta[k]
    bound = law.vsc_gain * np.linalg.norm(np.concatenate((x["q_err"], x["qd_err"])))
    tau = (Y @ law.theta_nominal + xi @ law.estimate - law.feedback @ s
           - law.sign * bound * (tr.T12_inv @ np.sign(s)))
    phi = -law.gain_inv @ (xi.T @ (tr.T12 @ s))
    return tau, clip_to_ball(law.estimate + law.dt * projection(law.estimate, phi, law.M_theta,
                                                                law.delta),
                             law.M_theta + law.delta)


@pytest.mark.parametrize("phase", ["APA_u", "APA_l"])
def test_phase_neural_law_equals_eq_5_29_in_numpy(phase):
    """The Chapter 5 neural law of each phase of ``ch5_apa_neural`` (one network of q2 in
    APA_u, passive; two of q1, q3 in APA_l), its networks and Θ step on floats, against
    Eq. (5.29) with numpy over 300 samples from a reset, with the region small enough that the
    projection and the clip act: torques and the final Θ to 1e-12."""
    import types
    supervisor = runtime.load(ARTIFACTS / "ch5_apa_neural.h5")
    law = supervisor.bank[phase]
    law.M_theta, law.delta = 2e-9, 1e-9
    plain = copy.copy(law)
    plain.update = types.MethodType(plain_phase_neural_update, plain)
    rng = np.random.default_rng(37)
    ms = [Measurement(*(0.3 * rng.standard_normal((5, 3))), configuration="APA")
          for _ in range(300)]
    for which in (law, plain):
        which.reset()
    got = np.array([law.step(k * law.dt, m).u for k, m in enumerate(ms)])
    want = np.array([plain.step(k * law.dt, m).u for k, m in enumerate(ms)])
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(law.estimate - plain.estimate).max() <= 1e-12 * np.abs(plain.estimate).max()
    assert law.estimate @ law.estimate > law.M_theta                  # the projection acted
    assert np.isclose(law.estimate @ law.estimate, law.M_theta + law.delta, rtol=1e-12)
