"""Cross-check of synth.solvers.riccati.hinfsyn against python-control's hinfsyn (SLICOT SB10AD).

Both γ and the ACHIEVED closed-loop norms (lti.hinf_norm of each closed loop) are compared:

* SB10AD reports its bisection estimate of γ, whose test is closed-loop stability rather than the
  Riccati conditions.  On EB1, EB2 and EB4 (and about a third of the random plants) that
  estimate lies far below the norm its own controller achieves (EB4: estimate ≈ 1.0, achieved
  ≈ 174); there only the achieved norms are comparable, and ours is the lower one.
* On some plants the controller SB10AD returns does not stabilize the loop (its own closed-loop
  matrix has right-half-plane poles), so its achieved norm is inf.

Our γ_bound must lie within the γ tolerance of SLICOT's estimate (where that estimate is
attained), our closed loop must be stable with ‖T_zw‖∞ ≤ γ_bound, and never worse than SLICOT's
achieved norm by more than the tolerance.  python-control's hinfsyn exposes no γ tolerance
(SB10AD runs with its default sqrt(eps)), so ours runs at RTOL.

SB10AD's answers on the random and COMPleib plants are recorded (``sb10ad_reference.py``:
its γ and its controller, whose closed-loop norm is computed here); the Chapter 2 plant and
the plants of ``LIVE`` run SB10AD at every run, which also checks the recording.
"""

import ctypes
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from synth.lti import hinf_norm, is_stable, lft
from synth.plant import Plant
from synth.problems.augmented import computed_torque_plant, performance_weight, uncertainty_weight
from synth.solvers import riccati
from synth.solvers.riccati import hinfsyn
from sb10ad_reference import Sb10adAnswer, recorded, sb10ad

control = pytest.importorskip("control")
slycot = pytest.importorskip("slycot")


def _single_threaded_slicot():
    """Pin the OpenBLAS bundled with slycot wheels to one thread: SB10AD works on tiny matrices
    and with threads it ran 10–20× slower on a busy machine (thread contention), which would
    push this suite from ~20 s to many minutes.  Other builds of slycot are left alone."""
    for lib in (Path(slycot.__file__).parent.parent / "slycot.libs").glob("libscipy_openblas*.so"):
        try:
            ctypes.CDLL(str(lib)).scipy_openblas_set_num_threads(1)
        except (OSError, AttributeError):
            pass


_single_threaded_slicot()

RTOL = 1e-3
DATA = Path(__file__).resolve().parents[1] / "data" / "compleib_regular.json"
ESTIMATE_BELOW_ACHIEVED = {"EB1", "EB2", "EB4"}
MAX_STATES = 24  # AC14, EB5 (40) and LAH (48) cost SLICOT 5–10 s each: left to the benchmark


def achieved_norm(P, answer: Sb10adAnswer) -> float:
    """‖T_zw‖∞ of ``P`` closed by SB10AD's controller."""
    cl = lft(P, answer.K)
    return hinf_norm(cl.A, cl.B, cl.C, cl.D)


def check(P, answer: Sb10adAnswer, estimate_attained=None):
    """Compare with SLICOT's ``answer`` on ``P``; ``estimate_attained`` None means: decide from
    SLICOT's own loop."""
    ours = hinfsyn(P, rtol=RTOL)
    gamma_sly, achieved_sly = answer.gamma, achieved_norm(P, answer)
    cl = lft(P, ours.K)
    assert is_stable(cl.A)
    assert ours.gamma <= ours.gamma_bound * (1 + 1e-5)  # 1- and 2-block loops sit at γ exactly
    assert ours.gamma <= achieved_sly * (1 + RTOL)
    if estimate_attained is None:
        estimate_attained = achieved_sly <= gamma_sly * (1 + RTOL)
    if estimate_attained:
        assert abs(ours.gamma_bound - gamma_sly) <= RTOL * gamma_sly
    else:
        assert achieved_sly > gamma_sly * (1 + 10 * RTOL)
    return ours, gamma_sly, achieved_sly


def chapter2_plant():
    return computed_torque_plant(np.diag([20, 30, 55.0]), np.diag([6, 8, 10.5]),
                                 performance_weight(2.2, 0.44, 1e-5),
                                 uncertainty_weight(100, 70, 1e-4), output_scale=100)


def test_chapter2_plant():
    P = chapter2_plant()
    ours, gamma_sly, achieved_sly = check(P, sb10ad(P), estimate_attained=True)
    assert gamma_sly == pytest.approx(0.50166, rel=1e-5)
    assert achieved_sly == pytest.approx(0.50166, rel=1e-5)


def random_plant(seed):
    """A generic random plant: the assumptions hold with probability one.  D11 ≠ 0 for a third
    of the seeds, D22 ≠ 0 for a quarter; the spectral abscissa of A is in [−1, 0.5] (strongly
    unstable random plants give γ ~ 1e4, where SB10AD's γ scan takes minutes)."""
    rng = np.random.default_rng(1000 + seed)
    n, nu, ny = rng.integers(2, 8), rng.integers(1, 3), rng.integers(1, 3)
    nz, nw = nu + rng.integers(0, 3), ny + rng.integers(0, 3)
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) - rng.uniform(-1.0, 0.5)) * np.eye(n)
    D11 = 0.5 * rng.standard_normal((nz, nw)) if seed % 3 == 1 else np.zeros((nz, nw))
    D22 = rng.standard_normal((ny, nu)) if seed % 4 == 2 else None
    return Plant.from_blocks(A, rng.standard_normal((n, nw)),
                             rng.standard_normal((n, nu)), rng.standard_normal((nz, n)),
                             rng.standard_normal((ny, n)), D11, rng.standard_normal((nz, nu)),
                             rng.standard_normal((ny, nw)), D22)


RANDOM_SEEDS = range(24)


@pytest.mark.parametrize("seed", RANDOM_SEEDS)
def test_random_plants(seed):
    check(random_plant(seed), RECORDED[f"seed{seed}"])


def compleib():
    plants = json.loads(DATA.read_text())["plants"]
    return {name: Plant.from_blocks(*(np.array(m[k], float) for k in
                                      ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")))
            for name, m in plants.items()}


COMPLEIB = compleib()
COMPLEIB_CHECKED = sorted(n for n, P in COMPLEIB.items() if P.nx <= MAX_STATES)
RECORDED = recorded()
#: Plants on which SB10AD runs at every run to check its recorded answers (the cheapest ones).
LIVE = {"seed7": random_plant(7), "seed13": random_plant(13), "AC4": COMPLEIB["AC4"]}


@pytest.mark.parametrize("name", COMPLEIB_CHECKED)
def test_compleib(name):
    check(COMPLEIB[name], RECORDED[name], estimate_attained=name not in ESTIMATE_BELOW_ACHIEVED)


def test_the_recording_covers_exactly_the_checked_plants():
    assert sorted(RECORDED) == sorted([f"seed{s}" for s in RANDOM_SEEDS] + COMPLEIB_CHECKED)


@pytest.mark.parametrize("name", sorted(LIVE))
def test_recording_is_what_sb10ad_returns(name):
    """The installed SLICOT gives the recorded γ and a controller achieving the recorded
    controller's norm (1e-6: another BLAS may end SB10AD's bisection one step elsewhere; a
    changed plant or a stale recording moves both by far more)."""
    P, answer = LIVE[name], RECORDED[name]
    live = sb10ad(P)
    assert live.gamma == pytest.approx(answer.gamma, rel=1e-6)
    assert achieved_norm(P, live) == pytest.approx(achieved_norm(P, answer), rel=1e-6)


# ----- the γ test of the iteration against a full, independent one -------------------------

AGREE_OUTSIDE = 1e-4  # |γ/γ_opt − 1| beyond which both decisions must agree


def full_decision(P, gamma):
    """ZDG Thm. 17.1 at γ from scipy's solve_continuous_are (QZ on the extended pencil, in the
    plant's own coordinates): stabilizing X∞, Y∞ with small residuals, ≥ 0, ρ(X∞Y∞) < γ²."""
    sols = []
    for A, B, C, D, nw in ((P.A, P.B, P.C1, P.D[:P.nz], P.nw),
                           (P.A.T, P.C.T, P.B1.T, P.D[:, :P.nw].T, P.nz)):
        R = D.T @ D
        R[:nw, :nw] -= gamma**2 * np.eye(nw)
        try:
            X = sla.solve_continuous_are(A, B, C.T @ C, R, s=C.T @ D)
        except (np.linalg.LinAlgError, ValueError):
            return False
        gain = np.linalg.solve(R, B.T @ X + D.T @ C)
        residual = A.T @ X + X @ A - gain.T @ R @ gain + C.T @ C
        if np.linalg.norm(residual) > 1e-6 * (2 * np.linalg.norm(A.T @ X) + np.linalg.norm(C.T @ C)
                                              + np.linalg.norm(gain.T @ R @ gain)):
            return False  # what came back does not solve the equation: no stabilizing solution
        poles = np.linalg.eigvals(A - B @ gain)
        if np.any(poles.real >= -1e-8 * np.abs(poles)):  # a pole left on the jω axis
            return False
        ev = np.linalg.eigvalsh(0.5 * (X + X.T))
        if ev[0] < -1e-8 * max(abs(ev[-1]), 1.0):
            return False
        sols.append(X)
    return bool(np.max(np.abs(np.linalg.eigvals(sols[0] @ sols[1]))) < gamma**2)


def level_decision(P, gamma):
    """The test hinfsyn runs at one bisection level (block-wise Schur forms of the Hamiltonians)."""
    p = riccati._normalize(*riccati._check_plant(P))
    try:
        riccati._riccatis(p, 1.0 / gamma)
        return True
    except riccati._Infeasible:
        return False


def plain_bisection(P, rtol):
    """γ_bound of the plain geometric bisection, every level tested (hinfsyn before issue 14)."""
    p = riccati._normalize(*riccati._check_plant(P))
    lo, hi = riccati._d11_bound(p), 1e6
    while hi > lo * (1 + rtol):
        mid = np.sqrt(lo * hi) if lo > 0 else hi / 10
        try:
            riccati._riccatis(p, 1.0 / mid)
            hi = mid
        except riccati._Infeasible:
            lo = mid
    return hi


SWEEP_PLANTS = {"chapter2": chapter2_plant(), **{f"seed{s}": random_plant(s) for s in range(24)},
                **{n: P for n, P in COMPLEIB.items() if P.nx <= MAX_STATES}}


@pytest.mark.parametrize("name", sorted(SWEEP_PLANTS))
def test_level_decision_agrees_with_full_riccati_test(name):
    """On a γ sweep around γ_opt the level test and the full test agree (outside ±1e-4 of γ_opt)
    and pass above γ_opt, and hinfsyn, which decides most levels from its bracket, stops where
    the plain bisection testing every level stops.  Below γ_opt both tests may pass again on
    an island (seed13: on [1.19, 1.31], under γ_opt = 1.351, Y∞ ≥ 0 exists with X∞ = 0), which
    neither bisection visits."""
    P = SWEEP_PLANTS[name]
    assert hinfsyn(P, rtol=RTOL).gamma_bound == plain_bisection(P, RTOL)
    gamma_opt = hinfsyn(P, rtol=1e-7).gamma_bound
    offsets = np.geomspace(AGREE_OUTSIDE, 0.9, 9)
    for gamma in gamma_opt * np.concatenate([1 - offsets, 1 + offsets]):
        assert level_decision(P, gamma) == full_decision(P, gamma) >= (gamma > gamma_opt), gamma
