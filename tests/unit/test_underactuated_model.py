"""Tests of runtime.underactuated: configurations, phase order, partitions, torque map.

References: the book's Tables 6.1-6.2 (controlled joints per phase for three joints) and the
phase count of Eq. (6.6); and for every partition the full simulated arm, integrated through
``runtime.robots.actuation.constrained_dynamics`` with zero torque at the free passive joints
and the other passive joints held by their brakes, which solves the whole constrained model
(it never partitions into controlled and remaining joints).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.robots import PlanarArm
from runtime.robots.actuation import ACTIVE, FREE, LOCKED, applied_torque, constrained_dynamics
from runtime.underactuated import (CONTROLLED, LOCKED as ROLE_LOCKED, REMAINING, Phase,
                                   PhaseReference, SingularCoupling, active_joints,
                                   checked_configuration, configurations, control_phases,
                                   passive_joints, passive_reduced_dynamics, phase_count,
                                   phase_from_roles, phase_torque, quasi_lpv, quasi_lpv_torque,
                                   quasi_lpv_torque_map,
                                   reduced_dynamics, settled, skew_partition)

#: Tables 6.1 and 6.2: controlled joints (1-based) of each phase, in phase order.
BOOK_TABLES = {
    "AAP": [[1, 3], [1, 2]], "APA": [[2, 3], [1, 3]], "PAA": [[1, 3], [2, 3]],
    "APP": [[2], [3], [1]], "PAP": [[1], [3], [2]], "PPA": [[1], [2], [3]],
}
#: Phase names of Sect. 6.3.1.
BOOK_NAMES = {"APA": ["APA_u", "APA_l"], "PPA": ["PPA_u1", "PPA_u2", "PPA_l"], "AAA": ["AAA"]}

#: UARM-like links with gravity and friction so that every term of (5.2)-(5.21) is exercised.
ARM = PlanarArm([0.85, 0.85, 0.625], [0.203, 0.203, 0.203], [0.096, 0.096, 0.077],
                [0.0075, 0.0075, 0.006], viscous_friction=[0.05, 0.04, 0.03], gravity=9.81,
                payload=0.1)
ARM5 = PlanarArm([1.0, 0.9, 0.8, 0.7, 0.6], [0.3, 0.25, 0.25, 0.2, 0.2],
                 [0.15, 0.1, 0.12, 0.1, 0.08], [0.01, 0.008, 0.007, 0.005, 0.004],
                 viscous_friction=0.02, gravity=9.81)


def _codes(phase: Phase) -> np.ndarray:
    """Actuation codes of the simulated arm in a phase: passive joints free or locked."""
    codes = np.array([ACTIVE if c == "A" else FREE for c in phase.configuration])
    codes[list(phase.locked)] = LOCKED
    return codes


def _full_model_qdd(model, phase: Phase, q, qd, tau) -> np.ndarray:
    """Accelerations of the whole arm under ``tau`` with the phase's brakes holding."""
    codes = _codes(phase)
    locked = codes == LOCKED
    qd = np.where(locked, 0.0, qd)
    return constrained_dynamics(model, q, qd, applied_torque(tau, codes), locked).qdd


def _state(rng, n):
    return rng.uniform(-1.5, 1.5, n), rng.uniform(-2.0, 2.0, n)


# ---------------------------------------------------------------------------- configurations

def test_phase_order_reproduces_tables_6_1_and_6_2():
    for config, table in BOOK_TABLES.items():
        phases = control_phases(config)
        assert [[j + 1 for j in p.controlled] for p in phases] == table, config
    for config, names in BOOK_NAMES.items():
        assert [p.name for p in control_phases(config)] == names


def test_configurations_in_book_order():
    assert configurations(3) == ("AAA", "AAP", "APA", "PAA", "APP", "PAP", "PPA", "PPP")
    assert len(configurations(5)) == 2 ** 5
    assert configurations(4, (1,)) == ("AAAP", "AAPA", "APAA", "PAAA")


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_phase_rule_for_any_n(n):
    """Eq. (6.6)'s n_cp = ceil(n / n_a) phases; each passive joint set once, then kept locked;
    the last phase fully actuated; M_ur square in every phase."""
    for config in configurations(n, range(n)):
        phases = control_phases(config)
        n_a = len(active_joints(config))
        assert len(phases) == phase_count(config) == math.ceil(n / n_a)
        set_in = {}
        for k, p in enumerate(phases):
            assert p.index == k and len(p.controlled) == n_a
            assert len(p.remaining) == len(p.free)
            assert all(config[j] == "A" for j in p.remaining)
            for j in p.free:
                assert j not in set_in
                set_in[j] = k
            for j, k_set in set_in.items():
                if k_set < k:
                    assert j in p.locked
        assert sorted(set_in) == list(passive_joints(config))
        last = phases[-1]
        assert last.controlled == active_joints(config) and last.locked == passive_joints(config)
        # the roles round-trip through their stored form
        for p in phases:
            assert phase_from_roles(config, p.name, p.index, p.roles) == p


def test_bad_configurations_and_phases_are_refused():
    for bad in ("", "AXA", 3, "apa"):
        with pytest.raises(ValueError, match="letters A"):
            checked_configuration(bad)
    with pytest.raises(ValueError, match="no active joint"):
        control_phases("PPP")
    with pytest.raises(ValueError, match="neither controlled nor locked"):
        Phase("APA", "bad", 0, (0, 2), (1,), ())
    with pytest.raises(ValueError, match="partition"):
        Phase("APA", "bad", 0, (1, 2), (), ())
    with pytest.raises(ValueError, match="unlocked active"):
        Phase("APA", "bad", 0, (0, 1, 2), (), ())


# ---------------------------------------------------------------------------- partitions

def _phases_of(configs):
    return [p for c in configs for p in control_phases(c)]


PHASES3 = _phases_of(configurations(3, (0, 1, 2)))


@pytest.mark.parametrize("phase", PHASES3, ids=lambda p: p.name)
def test_torque_map_5_18_reproduces_commanded_accelerations(phase):
    """Sect. 5.6.1 / Eq. (5.18): the torques applied to the full arm give q̈_c as commanded;
    zero torque at every passive joint."""
    rng = np.random.default_rng(7 + phase.index)
    for _ in range(5):
        q, qd = _state(rng, 3)
        qdd_c = rng.normal(0.0, 3.0, len(phase.controlled))
        tau = phase_torque(ARM, phase, q, qd, qdd_c)
        assert np.all(tau[list(passive_joints(phase.configuration))] == 0.0)
        qdd = _full_model_qdd(ARM, phase, q, qd, tau)
        np.testing.assert_allclose(qdd[list(phase.controlled)], qdd_c, rtol=0, atol=1e-10)
        assert np.all(qdd[list(phase.locked)] == 0.0)


@pytest.mark.parametrize("phase", PHASES3 + _phases_of(["APAAP", "PPAAP"]), ids=lambda p: p.name)
def test_reduced_dynamics_5_3_and_quasi_lpv_5_5(phase):
    """τ_a of Eq. (5.3) reproduces q̈_c on the full arm; the torque (5.6) of an input ū gives the
    error dynamics x̃̇_c = Ā x̃_c + B̄ ū of Eq. (5.5) on the full arm."""
    model = ARM if phase.n == 3 else ARM5
    rng = np.random.default_rng(11 + phase.index)
    c, r = list(phase.controlled), list(phase.remaining)
    for _ in range(4):
        q, qd = _state(rng, phase.n)
        qd[list(phase.locked)] = 0.0
        qdd_c = rng.normal(0.0, 3.0, len(c))
        red = reduced_dynamics(model, phase, q, qd)
        tau = np.zeros(phase.n)
        tau[list(phase.active)] = red.M @ qdd_c + red.C @ qd[c] + red.D @ qd[r] + red.F + red.G
        np.testing.assert_allclose(_full_model_qdd(model, phase, q, qd, tau)[c], qdd_c, atol=1e-10)
        np.testing.assert_allclose(tau, phase_torque(model, phase, q, qd, qdd_c), atol=1e-10)
        # (5.5)-(5.6): reference velocity/acceleration and an arbitrary ū
        qd_ref, qdd_ref, u = (rng.normal(0.0, 1.0, len(c)) for _ in range(3))
        lpv = quasi_lpv(model, phase, q, qd)
        x = np.concatenate([rng.normal(0.0, 0.1, len(c)), qd[c] - qd_ref])
        tau = quasi_lpv_torque(model, phase, q, qd, qd_ref, qdd_ref, u)
        xdot_lower = _full_model_qdd(model, phase, q, qd, tau)[c] - qdd_ref
        np.testing.assert_allclose(xdot_lower, (lpv.A @ x + lpv.B @ u)[len(c):], atol=1e-10)
        np.testing.assert_array_equal(lpv.A[:len(c), len(c):], np.eye(len(c)))


class _NumpyOnly:
    """ARM's M, C, F, G without its float torque kernel (the protocol's methods only)."""

    def __init__(self, arm):
        self.n, self.mass_matrix, self.coriolis_matrix = arm.n, arm.mass_matrix, arm.coriolis_matrix
        self.friction_torque, self.gravity_torque = arm.friction_torque, arm.gravity_torque


@pytest.mark.parametrize("phase", PHASES3 + _phases_of(["APAAP", "PPAAP"]), ids=lambda p: p.name)
def test_regrouped_torque_5_6_equals_the_reduced_form(phase):
    """The law's per-sample torque (y = M α + C v + F + G by the arm's kernel, then the second
    block row eliminated) equals quasi_lpv_torque's τ_a = M̄0(q̈_c^d + ū) + C̄0 q̇_c^d + D̄0 q̇_r +
    F̄0 + Ḡ0 to rounding, with and without the kernel, and is zero outside the active joints."""
    model = ARM if phase.n == 3 else ARM5
    rng = np.random.default_rng(29 + phase.index)
    fast = quasi_lpv_torque_map(phase)
    for arm in (model, _NumpyOnly(model)):
        for _ in range(6):
            q, qd = _state(rng, phase.n)
            qd[list(phase.locked)] = 0.0
            qd_ref, qdd_ref, u = (rng.normal(0.0, 2.0, len(phase.controlled)) for _ in range(3))
            reference = quasi_lpv_torque(model, phase, q, qd, qd_ref, qdd_ref, u)
            tau = fast(arm, q, qd, qd_ref, qdd_ref, u)
            np.testing.assert_allclose(tau, reference, rtol=0, atol=1e-12 * np.abs(reference).max())
            assert np.all(tau[[j for j in range(phase.n) if j not in phase.active]] == 0.0)


@pytest.mark.parametrize("phase", PHASES3, ids=lambda p: p.name)
def test_skew_partition_5_12_keeps_skew_symmetry(phase):
    """Ṁ_cc − 2 C_cc is skew (Ṁ_cc by central differences of M along q̇), and the blocks of
    (5.12) with the applied torques satisfy both block rows of Eq. (5.12) on the full arm."""
    rng = np.random.default_rng(3)
    c, r = list(phase.controlled), list(phase.remaining)
    q, qd = _state(rng, 3)
    qd[list(phase.locked)] = 0.0
    h = 1e-6
    mdot = (ARM.mass_matrix(q + h * qd) - ARM.mass_matrix(q - h * qd)) / (2 * h)
    part = skew_partition(ARM, phase, q, qd)
    N = mdot[np.ix_(c, c)] - 2.0 * part.C_cc
    np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7)
    qdd_c = rng.normal(0.0, 2.0, len(c))
    tau = phase_torque(ARM, phase, q, qd, qdd_c)
    qdd = _full_model_qdd(ARM, phase, q, qd, tau)
    top = part.M_cc @ qdd[c] + part.M_cr @ qdd[r] + part.C_cc @ qd[c] + part.C_cr @ qd[r] + part.F_c + part.G_c
    bottom = part.M_rc @ qdd[c] + part.M_rr @ qdd[r] + part.C_rc @ qd[c] + part.C_rr @ qd[r] + part.F_r + part.G_r
    np.testing.assert_allclose(top, tau[c], atol=1e-10)
    np.testing.assert_allclose(bottom, tau[r], atol=1e-10)


PASSIVE_ONLY = [p for p in _phases_of(configurations(3, (2,)) + ("PAPAP",))
                if all(p.configuration[j] == "P" for j in p.controlled)]


@pytest.mark.parametrize("phase", PASSIVE_ONLY, ids=lambda p: p.name)
def test_passive_reduced_dynamics_5_21(phase):
    """τ_r of Eq. (5.21), with the model's C and with another factorization D q̇ = C q̇, gives
    q̈_c on the full arm."""
    model = ARM if phase.n == 3 else ARM5
    rng = np.random.default_rng(5)
    c, r = list(phase.controlled), list(phase.remaining)
    q, qd = _state(rng, phase.n)
    qd[list(phase.locked)] = 0.0
    C = model.coriolis_matrix(q, qd)
    w = rng.normal(size=phase.n)
    w -= (w @ qd) / (qd @ qd) * qd                      # w ⟂ q̇: (v wᵀ) q̇ = 0
    for D in (None, C + np.outer(rng.normal(size=phase.n), w)):
        red = passive_reduced_dynamics(model, phase, q, qd, D)
        qdd_c = rng.normal(0.0, 2.0, len(c))
        tau = np.zeros(phase.n)
        tau[r] = red.M @ qdd_c + red.D @ qd[c] + red.E @ qd[r] + red.F + red.G
        np.testing.assert_allclose(_full_model_qdd(model, phase, q, qd, tau)[c], qdd_c, atol=1e-10)
    with pytest.raises(ValueError, match="passive joints only"):
        passive_reduced_dynamics(model, control_phases(phase.configuration)[-1], q, qd)


def test_singular_coupling_names_configuration_and_phase():
    """AAP_u drives joint 3 through joint 2: M_32 = I3 + m3 lc3² + m3 l2 lc3 cos q3 vanishes at
    cos q3 = −(I3 + m3 lc3²)/(m3 l2 lc3) for a short lc3 on a long l2."""
    arm = PlanarArm([1.0, 1.0, 1.0], [0.5, 0.5, 0.5], [0.25, 0.25, 0.1], [0.01, 0.01, 0.001])
    q3 = math.acos(-(0.001 + 1.0 * 0.1**2) / (1.0 * 0.5 * 0.1))
    phase = control_phases("AAP")[0]
    q, qd = np.array([0.3, -0.2, q3]), np.array([0.1, 0.2, 0.3])
    assert abs(arm.mass_matrix(q)[2, 1]) < 1e-12
    with pytest.raises(SingularCoupling, match=r"configuration AAP, phase AAP_u: .*M_ur"):
        phase_torque(arm, phase, q, qd, np.zeros(2))
    with pytest.raises(SingularCoupling, match="AAP_u"):
        reduced_dynamics(arm, phase, q, qd)
    phase_torque(arm, phase, q + [0, 0, 0.05], qd, np.zeros(2))     # away from it: fine


def test_phase_reference_and_settled():
    ref = PhaseReference(2.0, np.array([0.1, 0.0]), np.array([0.5, 0.0]), np.array([0.3, 1.0]),
                         np.array([1.0, 4.0]))
    pos, vel, acc = ref(2.0)
    np.testing.assert_allclose(pos, [0.1, 0.0])
    np.testing.assert_allclose(vel, [0.5, 0.0])
    np.testing.assert_allclose(acc, 0.0, atol=1e-15)
    pos, vel, acc = ref(6.0)
    np.testing.assert_allclose(pos, [0.3, 1.0])
    np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    # velocity is the derivative of position (central difference)
    h = 1e-6
    np.testing.assert_allclose((ref(2.7 + h)[0] - ref(2.7 - h)[0]) / (2 * h), ref(2.7)[1], rtol=1e-7)
    np.testing.assert_allclose((ref(2.7 + h)[1] - ref(2.7 - h)[1]) / (2 * h), ref(2.7)[2], rtol=1e-6)
    phase = control_phases("APA")[0]
    target = np.array([0.0, 0.35, 0.35])
    assert settled(phase, [9.0, 0.35 + 1e-4, 0.0], [5.0, 1e-3, 9.0], target, 2e-4, 2e-3)
    assert not settled(phase, [9.0, 0.35 + 3e-4, 0.0], [5.0, 1e-3, 9.0], target, 2e-4, 2e-3)
    assert not settled(phase, [9.0, 0.35, 0.0], [5.0, 3e-3, 9.0], target, 2e-4, 2e-3)
    assert not settled(control_phases("APA")[1], target, np.zeros(3), target, 1.0, 1.0)
