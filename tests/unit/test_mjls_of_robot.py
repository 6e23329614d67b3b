"""The robot form of ``mjls_of`` (Sects. 6.6.3, 6.6.5): the LMIs in balanced units against
python-control's H∞ synthesis (Riccati, Glover–Doyle) on a one-state model, the unit change
against the closed-loop norm it must scale, the continuous model against the held model of
the state-feedback kinds (scipy's zero-order hold), the rate matrix against the one printed
in Sect. 6.6.3, the runtime law against its recursion, and bad input (exit 2)."""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest
import yaml
from scipy.signal import cont2discrete

from runtime.laws.base import Measurement
from runtime.laws.markov_robot import RobotMarkovOutputFeedback
from runtime.underactuated import control_phases
from synth.methods.mjls_of import discretize
from synth.problems.markov import ContinuousMarkovModel
from synth.solvers import mjls_ct as ct
from synth.solvers.mjls_of import (Balance, balance_of, balanced, closed_loop, output_feedback,
                                   unbalanced_controller)
from tests.unit.kind_spec_helpers import dump, read, with_changes
from tests.unit.test_cli_errors import assert_empty, assert_one_line, cli, write

TWO_MODE = (Path(__file__).resolve().parents[2] / "specs" / "mjls_of_two_mode.yaml").read_text()
SPEC = yaml.safe_load((Path(__file__).resolve().parents[2] / "specs" / "ch6_apa_of.yaml").read_text())


def robot_model(*changes) -> ContinuousMarkovModel:
    return read(with_changes(SPEC, *changes)).model


def test_one_state_design_in_balanced_units_equals_the_riccati_synthesis():
    # AAA alone (N = 1, no jumps): the LMIs of Sect. 6.5 are the standard H∞ output-feedback
    # LMIs, whose optimum is the γ* of the Glover-Doyle Riccati synthesis (hinfsyn)
    m = robot_model((("model", "fault_sequence"), ["AAA"]), (("model", "phases", "APA_u"), None),
                    (("model", "phases", "APA_l"), None), (("model", "rates", "within"), 0.09))
    assert m.N == 1 and np.all(m.Lambda == 0)
    P = control.ss(m.A[0], np.hstack([m.W[0], m.B[0]]), np.vstack([m.C1[0], m.C2[0]]),
                   np.block([[np.zeros((6, 6)), m.D1[0]], [m.D2[0], np.zeros((3, 3))]]))
    gamma_star = control.hinfsyn(P, 3, 3)[2]
    d = output_feedback(m, balance=balance_of(m))
    assert d.gamma_opt == pytest.approx(gamma_star, rel=2e-3)
    assert d.balance.z == 128.0                       # the largest entry of [C1 D1] is beta = 100
    # the stored controller, in the model's units, meets gamma on the loop built by control
    A, B, W, C1, D1, C2, D2 = (M[0] for M in (m.A, m.B, m.W, m.C1, m.D1, m.C2, m.D2))
    loop = control.ss(np.block([[A, B @ d.Cc[0]], [d.Bc[0] @ C2, d.Ac[0]]]),
                      np.vstack([W, d.Bc[0] @ D2]), np.hstack([C1, D1 @ d.Cc[0]]), 0)
    assert np.max(control.poles(loop).real) < 0
    norm = control.linfnorm(loop)[0]
    assert gamma_star * (1 - 2e-3) < norm <= d.gamma
    # and its zero-order hold is the one of scipy
    Ad, Bd, Cd = discretize(d.Ac, d.Bc, d.Cc, 0.005)
    ref = cont2discrete((d.Ac[0], d.Bc[0], d.Cc[0], np.zeros((3, 3))), 0.005, method="zoh")
    np.testing.assert_allclose(Ad[0], ref[0], rtol=1e-12, atol=1e-12 * np.abs(ref[0]).max())
    np.testing.assert_allclose(Bd[0], ref[1], rtol=1e-12, atol=1e-12 * np.abs(ref[1]).max())


def test_balanced_units_keep_the_optimum_and_scale_the_closed_loop_norm_by_s():
    # the explicit two-mode problem: its optimum in other units equals the one in its own
    # (the feasible set is the same), and a controller moved between the units keeps its
    # closed-loop norm up to the factor s
    m = read(yaml.safe_load(TWO_MODE)).model
    b = Balance(np.array([2.0, 0.5]), np.array([4.0]), np.array([0.5]), 8.0)
    own, other = output_feedback(m), output_feedback(m, balance=b)
    assert other.gamma_opt == pytest.approx(own.gamma_opt, rel=2e-4)     # stage 1's gap
    mb = balanced(m, b)
    Bc, Cc = own.Bc * b.output[None, None, :], own.Cc / b.input[None, :, None]   # into b's units
    back = unbalanced_controller(own.Ac, Bc, Cc, b)
    np.testing.assert_allclose(back[1], own.Bc, rtol=1e-15)
    np.testing.assert_allclose(back[2], own.Cc, rtol=1e-15)
    cl, clb = closed_loop(m, own.Ac, own.Bc, own.Cc), closed_loop(mb, own.Ac, Bc, Cc)
    g = ct.hinf_norm(cl.A, cl.B, cl.C, m.Lambda, 1.1 * own.gamma, 1e-7)
    gb = ct.hinf_norm(clb.A, clb.B, clb.C, m.Lambda, 1.1 * own.gamma / b.z, 1e-7)
    assert g == pytest.approx(b.z * gb, rel=3e-7)
    assert g <= own.gamma


def test_continuous_model_held_over_dt_is_the_state_feedback_model():
    # the zero-padded continuous (A_i, B_i) held over 50 ms (scipy) equal the identity-padded
    # held model of the state-feedback kinds (Eq. 6.5) at the same 8 points per phase
    m = robot_model((("model", "sector"), 10))
    held = with_changes(SPEC, (("kind",), "mjls_h2"), (("dt",), 0.05),
                        (("model", "sector"), 10), (("model", "padding"), "identity"),
                        (("model", "rates"), None), (("model", "sensor_noise"), None),
                        (("model", "P"), np.eye(24).tolist()), (("synthesis",), None),
                        (("model", "detector", "dt"), 0.05), (("simulation",), None))
    for phase in ("AAA", "APA_u", "APA_l"):
        size = 3 if phase == "AAA" else 2
        held["model"]["phases"][phase]["K_D"] = np.zeros((size, size)).tolist()
    h = read(held).model
    assert m.N == h.N == 24
    for i in range(24):
        Ad, Bd = cont2discrete((m.A[i], m.B[i], np.eye(6), np.zeros((6, 3))), 0.05, method="zoh")[:2]
        np.testing.assert_allclose(Ad, h.A[i], rtol=0, atol=1e-12 * np.abs(Ad).max())
        np.testing.assert_allclose(Bd, h.B[i], rtol=0, atol=1e-12 * np.abs(Bd).max())
    # y: the controlled positions only; z = (alpha q_c, beta u)
    phases = control_phases("AAA") + control_phases("APA")
    for i in (0, 8, 16):
        mask = np.isin(np.arange(3), phases[i // 8].controlled)
        np.testing.assert_array_equal(m.C2[i][:, :3], np.diag(mask.astype(float)))
        np.testing.assert_array_equal(m.C1[i][:3, :3], 50.0 * np.diag(mask.astype(float)))
        np.testing.assert_array_equal(m.D1[i][3:], 100.0 * np.eye(3))
        np.testing.assert_array_equal(m.D2[i][:, 3:], 1e-2 * np.eye(3))


def test_rate_matrix_is_the_one_printed_in_sect_6_6_3():
    m = robot_model((("model", "sector"), 10))
    off = lambda rate: rate * (np.ones((8, 8)) - np.eye(8))           # noqa: E731
    eye, zero = np.eye(8), np.zeros((8, 8))
    expected = np.block([[off(0.09) - 0.73 * eye, 0.1 * eye, zero],
                         [zero, off(0.08) - 0.76 * eye, 0.2 * eye],
                         [zero, 0.2 * eye, off(0.08) - 0.76 * eye]])
    np.testing.assert_allclose(m.Lambda, expected, rtol=0, atol=1e-15)


def test_robot_law_runs_the_held_controller_per_markov_state():
    # AAA-APA with one point: blocks AAA, APA_u, APA_l; a 2-state controller per Markov state
    rng = np.random.default_rng(7)
    N, nv = 3, 2
    A, B, C = rng.standard_normal((N, nv, nv)), rng.standard_normal((N, nv, 3)), rng.standard_normal((N, 3, nv))
    roles = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0]])
    K_P = np.zeros((3, 3, 3))
    K_P[0] = np.diag([2.25, 2.0, 1.8])
    law = RobotMarkovOutputFeedback(A, B, C, 0.005, np.zeros((1, 3)), ("AAA", "APA_u", "APA_l"),
                                    ("AAA", "APA", "APA"), roles, K_P, np.zeros((3, 3, 3)),
                                    np.arange(3), np.zeros(3, int), np.full(3, 0.35), 1e-3, 1e-2)
    v, t = np.zeros(nv), 0.0
    for k, config in enumerate(["AAA", "AAA", "APA", "APA"]):
        q, qd, q_ref = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(3)
        cmd = law.step(t, Measurement(q, qd, q_ref, np.zeros(3), np.zeros(3), configuration=config))
        s = 0 if config == "AAA" else 1                   # APA starts in APA_u
        mask = np.isin(np.arange(3), [(0, 1, 2), (1, 2)][s]).astype(float)
        y = (q - q_ref) * mask
        active = np.array([1.0, 1.0, 1.0]) if s == 0 else np.array([1.0, 0.0, 1.0])
        np.testing.assert_allclose(cmd.u, (K_P[s] @ y + C[s] @ v) * active, rtol=1e-13, atol=1e-14)
        assert cmd.status["markov_state"] == s + 1
        np.testing.assert_array_equal(cmd.brakes, roles[s] == 2)
        v = A[s] @ v + B[s] @ y                           # v kept across the jump
        t += 0.005
    np.testing.assert_allclose(law.v, v, rtol=1e-13)


BAD = {
    "padding": ((("model", "padding"), "identity"), "model.padding", "unknown key"),
    "rate": ((("model", "rates", "fault"), -0.1), "model.rates.fault", ">= 0"),
    "noise": ((("model", "sensor_noise"), 0), "model.sensor_noise", "> 0"),
    "no-rates": ((("model", "rates"), None), "model.rates", "missing required key"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_robot_form_exits_2_naming_the_key(capsys, tmp_path, case):
    change, key, words = BAD[case]
    out = tmp_path / "out"
    out.mkdir()
    code, _, err = cli(capsys, "build", write(tmp_path, dump(with_changes(SPEC, change))), "-o", out)
    assert code == 2, err
    assert_one_line(err, words, f"'{key}'")
    assert_empty(out)


def test_sampled_radius_falls_back_to_the_dense_operator_when_arpack_fails(monkeypatch):
    # the held robot loops have eigenvalues clustered at r_σ (slow padded states), where
    # ARPACK may not converge: the radius then comes from all eigenvalues of the operator
    from scipy.sparse.linalg import ArpackNoConvergence

    from synth.solvers import mjls as core
    rng = np.random.default_rng(5)
    A = 0.3 * rng.standard_normal((4, 15, 15))           # N n² = 900 > DENSE_LIMIT
    P = np.full((4, 4), 0.25)

    def fails(*args, **kwargs):
        raise ArpackNoConvergence("no convergence", np.array([]), np.array([]))
    monkeypatch.setattr(core, "eigs", fails)
    r = core.ms_spectral_radius(A, P)
    # independent: the second-moment operator as Kronecker products, Σ_j p_ij A_iᵀ ⊗ A_iᵀ
    big = np.block([[P[i, j] * np.kron(A[i].T, A[i].T) for j in range(4)] for i in range(4)])
    assert r.method == "dense"
    assert r.value == pytest.approx(np.max(np.abs(np.linalg.eigvals(big))), rel=1e-10)


def test_paa_pap_rate_matrix_has_the_diagonal_printed_in_sect_6_6_5():
    # 6 phases x 8 points: the diagonal -0.76, -0.79, -0.79, -0.76, -0.82, -0.82 of Sect. 6.6.5
    # and its block pattern (Lambda_f from AAA to PAA_u and PAP_u1, from PAA_u to PAP_u1 and
    # from PAA_l to PAP_u2; Lambda_s between the phases of a configuration)
    spec = yaml.safe_load((Path(__file__).resolve().parents[2] / "specs" / "ch6_paa_pap_of.yaml").read_text())
    m = read(with_changes(spec, (("model", "joint_ranges"), [[0, 20], [-20, 0], [0, 20]]),
                          (("model", "sector"), 10))).model
    assert m.N == 48
    np.testing.assert_allclose(np.diag(m.Lambda).reshape(6, 8),
                               np.repeat([[-0.76], [-0.79], [-0.79], [-0.76], [-0.82], [-0.82]], 8, axis=1),
                               rtol=0, atol=1e-14)
    f, s_ = 0.1, 0.2
    pattern = np.array([[0, f, 0, f, 0, 0], [0, 0, s_, f, 0, 0], [0, s_, 0, 0, f, 0],
                        [0, 0, 0, 0, s_, 0], [0, 0, 0, s_, 0, s_], [0, 0, 0, s_, s_, 0]])
    blocks = m.Lambda.reshape(6, 8, 6, 8).transpose(0, 2, 1, 3)
    for a in range(6):
        for b in range(6):
            if a != b:
                np.testing.assert_allclose(blocks[a, b], pattern[a, b] * np.eye(8), rtol=0, atol=1e-15)


def test_newton_stops_at_the_rounding_floor_with_the_are_solution():
    # a badly scaled one-mode loop near its norm (P up to 1e9): the stabilizing solution of
    # AᵀP + PA + CᵀC + γ⁻²PBBᵀP = 0 against scipy's ARE solver (R = -γ² I), reached in 8
    # steps; on the step rule alone the steps jitter at the rounding floor for NEWTON_MAX
    from scipy.linalg import solve_continuous_are
    rng = np.random.default_rng(3)
    n = 12
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.01) * np.eye(n)
    T = np.diag(2.0 ** rng.integers(-6, 7, n))
    A = np.linalg.solve(T, A @ T)
    B, C = np.linalg.solve(T, rng.standard_normal((n, 3))), 1e4 * rng.standard_normal((2, n)) @ T
    Lam = np.zeros((1, 1))
    gamma = 1.001 * ct.hinf_norm(A[None], B[None], C[None], Lam, 1e9, 1e-9)
    brl = ct.bounded_real_riccati(A[None], B[None], C[None], Lam, gamma)
    ref = solve_continuous_are(A, B, C.T @ C, -gamma ** 2 * np.eye(3))
    assert brl.holds and brl.iterations <= 10
    # near γ* the solution is ill-conditioned (A + γ⁻²BBᵀP has abscissa -4.5e-4): equal to
    # 1e-5 of |P|, and ours has the smaller residual (9e-15 against scipy's 9e-10)
    np.testing.assert_allclose(brl.P[0], ref, rtol=0, atol=1e-5 * np.abs(ref).max())
    res = [np.abs(ct.riccati_residual(A[None], B[None], C[None], Lam, gamma, P[None])).max()
           for P in (brl.P, ref[None])]
    assert res[0] <= 1e-3 * res[1]
