"""The central gains of synth.solvers.mjls_of (closed-form L_i, F_i of the eliminated LMIs of
Sect. 6.5): the completed squares against the exact quadratic identity, and the recovery at a
point where the eliminated LMIs hold with the data's margin of 1e-7 only (stage 2 kept
without its re-solve at the point's scale, as at the book's N = 48 where that re-solve
fails): the per-mode interior point finds no negative λ_max there, the central gains make
every full LMI negative (written out densely), γ_opt equals Clarabel's on the full LMIs and
the loop's H∞ norm (bounded-real bisection of synth.solvers.mjls_ct) lies between γ_opt
and γ."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from synth.solvers import mjls_ct as ct
from synth.solvers import mjls_of as mo
from tests.unit.test_mjls_of_local import sparse_model


def _spd(rng, N, n):
    G = rng.standard_normal((N, n, n))
    return G @ np.swapaxes(G, 1, 2) + 0.5 * np.eye(n)


def _schur_x(m, X, L, g, i):
    """X̄_i + (X_iW_i + L_iD2_i)(·)ᵀ/g: the first LMI's Schur complement, written out."""
    S = (m.A[i].T @ X[i] + X[i] @ m.A[i] + L @ m.C2[i] + m.C2[i].T @ L.T
         + m.C1[i].T @ m.C1[i] + np.einsum("j,jab->ab", m.Lambda[i], X))
    T = X[i] @ m.W[i] + L @ m.D2[i]
    return S + T @ T.T / g


def _schur_y(m, Y, F, g, i):
    """The second LMI's Schur complement (of its −I, −diag(Y_j), −gI blocks), written out."""
    Z = m.C1[i] @ Y[i] + m.D1[i] @ F
    S = (m.A[i] @ Y[i] + Y[i] @ m.A[i].T + m.B[i] @ F + F.T @ m.B[i].T
         + m.Lambda[i, i] * Y[i] + Z.T @ Z + m.W[i] @ m.W[i].T / g)
    for j in range(m.N):
        if j != i and m.Lambda[i, j] > 0:
            S = S + m.Lambda[i, j] * Y[i] @ np.linalg.solve(Y[j], Y[i])
    return S


def test_central_gains_complete_the_squares():
    # S(L* + Δ) − S(L*) = Δ (D2D2ᵀ/g) Δᵀ and S(F* + Δ) − S(F*) = Δᵀ D1ᵀD1 Δ exactly: the
    # central gains minimize both Schur complements in the semidefinite order
    rng = np.random.default_rng(3)
    m = sparse_model(rng, N=4, n=3, r=2, mw=3, p=3, q=2)
    X, Y, g = _spd(rng, 4, 3), _spd(rng, 4, 3), 7.0
    c = mo.central_gains(m, X, Y, g)
    assert c.has_l.all() and c.has_f.all()
    for i in range(m.N):
        dL, dF = rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
        got = _schur_x(m, X, c.L[i] + dL, g, i) - _schur_x(m, X, c.L[i], g, i)
        ref = dL @ m.D2[i] @ m.D2[i].T @ dL.T / g
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * np.max(np.abs(ref)))
        got = _schur_y(m, Y, c.F[i] + dF, g, i) - _schur_y(m, Y, c.F[i], g, i)
        ref = dF.T @ m.D1[i].T @ m.D1[i] @ dF
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * np.max(np.abs(ref)))


def test_no_central_gain_without_a_regular_d():
    m = sparse_model(np.random.default_rng(4), N=3, n=3, r=2, mw=2, p=1, q=1)
    rng = np.random.default_rng(5)
    c = mo.central_gains(m, _spd(rng, 3, 3), _spd(rng, 3, 3), 2.0)
    assert not c.has_f.any() and c.has_l.all()       # D1ᵀD1 (2×2) of rank 1


def test_gains_recovered_at_the_data_margin_where_the_interior_point_cannot(monkeypatch):
    # stage 2 kept at the data's margin (its re-solve at the point's scale skipped, as when
    # it fails at N = 48): the eliminated LMIs hold with 1e-7 only
    import synth.solvers.mjls_of_local as ml
    base = sparse_model(np.random.default_rng(5), N=3)
    m, seen = dataclasses.replace(base, D2=0.1 * base.D2), []     # noise weight 0.1
    monkeypatch.setattr(ml, "solution_scale", lambda lmis, v: np.zeros(len(lmis)))
    recover = mo.recover_gains
    monkeypatch.setattr(mo, "recover_gains", lambda *a: seen.append(a[1]) or recover(*a))
    d = mo.output_feedback(m)
    assert d.status[-1] == "L, F recovered per mode" and len(d.status) == 3
    with monkeypatch.context() as mp:                  # the per-mode interior point alone
        mp.setattr(mo, "_central_if_negative", lambda *a: None)
        assert recover(m, seen[0], 1e-7) is None
    clarabel = mo.output_feedback(m, solver="clarabel")          # the full LMIs
    assert d.gamma_opt == pytest.approx(clarabel.gamma_opt, rel=1e-5)
    eigs = mo.lmi_max_eigs(m, d.X, d.Y, d.L, d.F, d.gamma_lmi)
    assert max(float(np.max(e)) for e in eigs.values()) < -5e-8   # the LMIs' margin 1e-7, halved
    cl = mo.closed_loop(m, d.Ac, d.Bc, d.Cc)
    assert ct.ms_spectral_abscissa(cl.A, m.Lambda).value < 0
    norm = ct.hinf_norm(cl.A, cl.B, cl.C, m.Lambda, 10 * d.gamma)
    assert d.gamma_opt * (1 - 1e-5) < norm <= d.gamma
