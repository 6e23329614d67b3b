"""The LMIs of Sect. 6.5 in local variables (synth.solvers.mjls_of_local): the per-mode
assembly against the dense one of ``of_lmis``, the block-by-block Schur complement against the
dense batches of synth.solvers.sdp, and the elimination of L_i, F_i by the projection lemma
against Clarabel on the full LMIs (same optimum) and against the closed loop's H∞ norm."""

from __future__ import annotations

import numpy as np
import pytest

from synth.problems.markov import ContinuousMarkovModel
from synth.solvers import mjls_ct as ct
from synth.solvers.lmi_core import lmi_groups
from synth.solvers.mjls_of import (closed_loop, lmi_max_eigs, of_lmis, of_local_lmis,
                                   output_feedback)
from synth.solvers.mjls_of_local import local_batches
from synth.solvers.sdp import batches_from_rows


def sparse_model(rng, N=5, n=3, r=1, mw=2, p=2, q=1) -> ContinuousMarkovModel:
    """A random N-mode model whose rate matrix has zeros (each mode jumps to two others)."""
    Lam = np.zeros((N, N))
    for i in range(N):
        Lam[i, [(i + 1) % N, (i + 3) % N]] = rng.uniform(0.1, 1.0, 2)
        Lam[i, i] = -Lam[i].sum()
    shape = lambda *s: rng.standard_normal((N,) + s)  # noqa: E731
    return ContinuousMarkovModel(shape(n, n), shape(n, r), shape(n, mw), shape(p, n), shape(p, r),
                                 shape(q, n), shape(q, mw), Lam, tuple(f"m{i}" for i in range(N)))


def test_local_lmis_equal_the_dense_assembly():
    m = sparse_model(np.random.default_rng(0))
    main, caps, lay = of_lmis(m)
    local, local_caps, lay2 = of_local_lmis(m)
    assert lay2.nv == lay.nv and len(local) == len(main) and len(local_caps) == len(caps)
    v = np.random.default_rng(1).standard_normal(lay.nv)
    for dense, loc in zip(main + caps, local + local_caps):
        ref = dense.psd_rows() @ np.concatenate([[1.0], v])
        got = loc.rows[:, 0] + loc.rows[:, 1:] @ v[loc.support]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))
    # each first LMI holds only X_i and its neighbours' X_j: (1 + 2) * 6 + 3 (L_i) + 1 (g)
    assert {loc.support.size for loc in local[0::3]} == {3 * 6 + 3 + 1}


def test_block_schur_complement_equals_the_dense_batches():
    rng = np.random.default_rng(2)
    m = sparse_model(rng)
    main, _, lay = of_lmis(m)
    local, _, _ = of_local_lmis(m)
    fixed = {lay.it: 0.0}
    dense = batches_from_rows(lmi_groups(main), np.zeros(len(main)), fixed)
    batches, free = local_batches(local, np.zeros(len(local)), lay.nv, fixed)
    assert free.size == lay.nv - 1
    pieces, ref = {}, 0.0
    for b in dense:                       # one LMI per dense batch, in the order of main
        G = rng.standard_normal((2, 1, b.s, b.s))
        S, Z = G @ np.swapaxes(G, -1, -2) + b.s * np.eye(b.s)
        S_inv = np.linalg.inv(S)
        ref = ref + b.schur(np.linalg.cholesky(S_inv).transpose(0, 2, 1), np.linalg.cholesky(Z),
                            S_inv, Z)
        pieces.setdefault(b.s, []).append((S_inv, Z, b.flat, b.F0))
    got = 0.0
    for b in batches:                     # one batch per size, blocks in the same order
        S_inv, Z, flat, F0 = (np.concatenate([p[k] for p in pieces[b.s]], axis=1 if k == 2 else 0)
                              for k in range(4))
        got = got + b.schur(None, None, S_inv, Z)
        np.testing.assert_allclose(b.F0, F0, atol=1e-15)
        v = rng.standard_normal(b.m)
        np.testing.assert_allclose(b.apply(v).reshape(-1), v @ flat, atol=1e-12)
        W = rng.standard_normal(b.F0.shape)
        np.testing.assert_allclose(b.adjoint(W), flat @ W.reshape(-1), atol=1e-12)
        np.testing.assert_allclose(b.flat[:, 0], np.linalg.norm(flat, axis=1), atol=1e-12)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))


def two_mode_model() -> ContinuousMarkovModel:
    """The plant of specs/mjls_of_two_mode.yaml: actuator at 40 % in the second mode."""
    A = np.array([[0.0, 1.0], [2.0, -0.5]])
    st = lambda M: np.stack([M, M])  # noqa: E731
    return ContinuousMarkovModel(st(A), np.stack([[[0.0], [1.0]], [[0.0], [0.4]]]),
                                 st(np.array([[0.0, 0.0], [1.0, 0.0]])),
                                 st(np.array([[1.0, 0.0], [0.0, 0.0]])), st(np.array([[0.0], [1.0]])),
                                 st(np.array([[1.0, 0.0]])), st(np.array([[0.0, 1.0]])),
                                 np.array([[-0.5, 0.5], [2.0, -2.0]]), ("nominal", "degraded"))


def test_eliminated_gains_keep_the_optimum_and_the_loop_meets_gamma():
    m = two_mode_model()
    full = output_feedback(m, solver="clarabel")             # Clarabel on the LMIs with L, F
    red = output_feedback(m, eliminate=True)                 # structured IPM on X, Y, g only
    assert red.gamma_opt == pytest.approx(full.gamma_opt, rel=1e-5)
    eigs = lmi_max_eigs(m, red.X, red.Y, red.L, red.F, red.gamma_lmi)
    assert max(float(np.max(e)) for e in eigs.values()) < 0
    cl = closed_loop(m, red.Ac, red.Bc, red.Cc)
    assert ct.ms_spectral_abscissa(cl.A, m.Lambda).value < 0
    norm = ct.hinf_norm(cl.A, cl.B, cl.C, m.Lambda, 10 * red.gamma)
    assert full.gamma_opt * (1 - 1e-5) < norm <= red.gamma


def test_no_dense_fallback_beyond_its_memory_budget(monkeypatch):
    # the local interior point failing on a problem whose dense LMIs exceed DENSE_BYTES: a
    # one-line InfeasibleError naming the size, instead of allocating them
    import synth.solvers.mjls_of as mo
    from synth.errors import InfeasibleError
    monkeypatch.setattr(mo, "solve_two_stage_local", lambda *a, **k: None)
    monkeypatch.setattr(mo, "DENSE_BYTES", 1000)
    with pytest.raises(InfeasibleError, match=r"dense form would take 0\.0 GiB"):
        output_feedback(two_mode_model())


def test_own_solution_scale_is_each_lmis_own_size():
    # against the dense assembly: the largest |v| among the variables a dense LMI has a
    # nonzero coefficient for, and its own |F(v)|, per LMI (the caps include u)
    from synth.solvers.mjls_of_local import own_solution_scale
    m = sparse_model(np.random.default_rng(2))
    main, caps, lay = of_lmis(m)
    local, local_caps, _ = of_local_lmis(m)
    v = np.random.default_rng(3).standard_normal(lay.nv)
    v[lay.iu] = 1e3                                   # the caps' bound, far above the rest
    got = own_solution_scale(local + local_caps, v)
    for k, dense in enumerate(main + caps):
        rows = dense.psd_rows()
        used = np.flatnonzero(np.any(rows[:, 1:] != 0, axis=0))
        ref = max(1.0, float(np.max(np.abs(v[used]))),
                  float(np.max(np.abs(rows @ np.concatenate([[1.0], v])))))
        assert got[k] == pytest.approx(ref, rel=1e-12)
    assert np.all(got[:len(local)] < 1e3) and np.all(got[len(local):] >= 1e3)
