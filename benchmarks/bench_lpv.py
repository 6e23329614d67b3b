"""Benchmark: gridded LPV state-feedback synthesis, Sect. 3.4.1, on the Sect. 3.5.3 problem.

The problem is specs/ch3_lpv_sf.yaml (the UARM's quasi-LPV model (3.4), ρ = [q̃2, q̃3]) with
L = 3, 5, 9, 15 points per parameter (L² grid points × 4 rate vertices of (3.31) plus L²
positivity LMIs).  Each case runs in a fresh process and times:

* assembly        numpy coefficient arrays of every LMI (``sf_lmis`` + ``lmi_groups``);
* canonicalize    building the stage-1 cvxpy problem and its ``get_problem_data`` for Clarabel;
* naive build     the same stage-1 problem written the usual way — one ``cp.bmat`` per LMI
                  from per-LMI cvxpy expressions — up to its canonicalization;
* solve           Clarabel's stage 1 alone, then the whole two-stage design (spec back-off)
                  with Clarabel only and with the default solver (the structured
                  interior-point method of ``synth.solvers.sdp``), and their ratio;
* certify, total  the refined-grid certificate, and the default design end to end
                  (assembly, both stages, certificate: "built and verified");

with peak Python/numpy memory (tracemalloc, in a second untimed run) of assembly,
canonicalization and the naive build, and the process's peak resident set (which includes
Clarabel's baseline run in the same process).

Usage:  python benchmarks/bench_lpv.py [--L 3 5 9 15] [--naive-max-L 9]

Measured on the 2-core machine (OPENBLAS_NUM_THREADS=1, otherwise idle): L = 5 (125 LMIs of
size 12, 65 variables) is built and verified in 1.25 s: assembly and canonicalization 0.07 s
(the naive formulation 1.45 s, 21×), both stages 1.22 s with the structured method against
3.49 s with Clarabel (2.8×; 3.0–3.5× at the other sizes, with the same γ and gains), the
certificate 0.013 s.  Measured scaling with the number of LMIs K: assembly K^0.85,
canonicalization K^0.73, naive build K^0.94, Clarabel's design K^1.21, the structured
method's K^1.15 (its per-iteration work is linear in K; the iteration count grows slowly,
57 at L = 5); L = 15 (1125 LMIs) takes 15 s against Clarabel's 53 s.  (Those figures predate
issue 14's pass on the structured method; ``bench_lpv_ipm.py`` times today's against the
previous one, see docs/performance.md.)
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import resource
import time
import tracemalloc
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np

import yaml

from synth.lpv import LPVProblem, rate_vertices
from synth.methods.lpv import read_lpv_sf
from synth.problems.lpv_design import LPVDesignProblem
from synth.solvers.lmi_core import STAGE1_OPTIONS, cvx_problem, lmi_groups, unit
from synth.solvers.lpv_sf import lpv_state_feedback, sf_lmis
from synth.spec import parse_spec

SPEC = Path(__file__).resolve().parent.parent / "specs" / "ch3_lpv_sf.yaml"


def spec_problem(L: int) -> LPVDesignProblem:
    """The Sect. 3.5.3 state-feedback problem of specs/ch3_lpv_sf.yaml with L points per axis."""
    data = yaml.safe_load(SPEC.read_text())
    for axis in data["scheduling"]:
        axis["points"] = L
    return read_lpv_sf(parse_spec(yaml.safe_dump(data), str(SPEC)))


PROBLEM = spec_problem


def _timed(fn):
    """(result, seconds, peak MB of Python/numpy allocations) of fn().

    Timed without tracemalloc (its hooks slow object-heavy code such as cvxpy's expression
    trees several-fold), then run again under tracemalloc for the memory peak.
    """
    t0 = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t0
    del out
    tracemalloc.start()
    out = fn()
    peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
    tracemalloc.stop()
    return out, dt, peak


def naive_problem(problem: LPVProblem, eps: float = 1e-8) -> cp.Problem:
    """Stage 1 written per LMI: cvxpy matrix variables, one cp.bmat per (point, vertex)."""
    pts = problem.grid
    p = problem.plant_at(pts, output_feedback=False)
    phi, dphi = problem.basis_at(pts)
    R = np.swapaxes(p["D12"], 1, 2) @ p["D12"]
    Ahat = p["A"] - p["B2"] @ np.linalg.solve(R, np.swapaxes(p["D12"], 1, 2) @ p["C1"])
    BB = p["B2"] @ np.linalg.solve(R, np.swapaxes(p["B2"], 1, 2))
    proj = np.eye(p["C1"].shape[1]) - p["D12"] @ np.linalg.solve(R, np.swapaxes(p["D12"], 1, 2))
    C1t = proj @ p["C1"]
    n, q = Ahat.shape[1], C1t.shape[1]
    Xs = [cp.Variable((n, n), symmetric=True) for _ in range(phi.shape[1])]
    h = cp.Variable()
    rates = rate_vertices(problem.rate_bounds, np.ones(problem.m, bool))
    cons = []
    for k in range(len(pts)):
        Xk = sum(phi[k, i] * Xs[i] for i in range(len(Xs)))
        cons.append(Xk >> eps * np.eye(n))
        for rate in rates:
            Xd = sum(float(dphi[k, i] @ rate) * Xs[i] for i in range(len(Xs)))
            E = Ahat[k] @ Xk + Xk @ Ahat[k].T - Xd - BB[k] + h * (p["B1"][k] @ p["B1"][k].T)
            lmi = cp.bmat([[E, Xk @ C1t[k].T], [C1t[k] @ Xk, -np.eye(q)]])
            cons.append(lmi << -eps * np.eye(n + q))
    return cp.Problem(cp.Maximize(h), cons)


def run_case(L: int, naive: bool) -> dict:
    warnings.simplefilter("ignore")      # cvxpy's note that N-d expressions use its SciPy backend
    design_problem = PROBLEM(L)
    problem, backoff = design_problem.lpv, design_problem.options.backoff
    asm, t_asm, m_asm = _timed(lambda: sf_lmis(problem))
    groups, t_rows, m_rows = _timed(lambda: lmi_groups(asm.stacks))
    eps = 1e-8 * np.ones(len(groups))
    bounds = [(asm.it, 0.0, 0.0), (asm.ih, 0.0, None)]
    cost = unit(asm.nv, asm.ih, -1.0)

    def canonicalize():
        prob = cvx_problem(groups, eps, asm.nv, cost, bounds)[0]
        prob.get_problem_data(cp.CLARABEL)
        return prob

    prob, t_can, m_can = _timed(canonicalize)
    prob.solve(solver=cp.CLARABEL, **STAGE1_OPTIONS)
    out = dict(L=L, lmis=sum(s.count for s in asm.stacks), size=asm.stacks[0].size, nv=asm.nv,
               assembly=t_asm + t_rows, assembly_mb=max(m_asm, m_rows), canon=t_can,
               canon_mb=m_can, solve1=prob.solver_stats.solve_time,
               iters1=prob.solver_stats.num_iters)
    for solver in ("clarabel", "auto"):            # the baseline first, the default last
        t0 = time.perf_counter()
        design = lpv_state_feedback(problem, backoff=backoff, solver=solver)
        out[f"total_{solver}"] = time.perf_counter() - t0
        out[f"solve_{solver}"] = design.stats.solve_s
        out[f"gamma_{solver}"] = design.gamma
    out.update(backoff=backoff, certify=design.stats.certify_s, gamma_opt=design.gamma_opt, gamma=design.gamma,
               gain=design.certificate.max_gain_norm, cond=design.certificate.max_cond_X,
               passed=design.certificate.passed, status="/".join(design.stats.status))
    out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    if naive:
        _, t_naive, m_naive = _timed(lambda: naive_problem(problem).get_problem_data(cp.CLARABEL))
        out.update(naive=t_naive, naive_mb=m_naive)
    return out


def _slope(x, y) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, nargs="+", default=[3, 5, 9, 15])
    ap.add_argument("--naive-max-L", type=int, default=9,
                    help="largest L for which the naive per-LMI formulation is also built")
    args = ap.parse_args()
    rows = []
    for L in args.L:                     # one fresh process per case: clean peak RSS
        with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as ex:
            rows.append(ex.submit(run_case, L, L <= args.naive_max_L).result())
        r = rows[-1]
        print(f"L={L:2d}: {r['lmis']} LMIs ({r['size']}x{r['size']}), {r['nv']} variables, "
              f"status {r['status']}", flush=True)
    print()
    print(" L  LMIs | assembly s (MB) | canon s (MB) | build s | naive build s (MB) ratio |"
          " Clarabel stage 1 s [it] | two stages: Clarabel s  IPM s  ratio | certify s |"
          " total s | peak RSS MB")
    for r in rows:
        build = r["assembly"] + r["canon"]
        naive = (f"{r['naive']:8.2f} ({r['naive_mb']:5.0f}) {r['naive'] / build:5.1f}x"
                 if "naive" in r else "       —               ")
        print(f"{r['L']:2d} {r['lmis']:5d} | {r['assembly']:7.3f} ({r['assembly_mb']:5.0f}) |"
              f" {r['canon']:6.3f} ({r['canon_mb']:4.0f}) | {build:7.3f} | {naive} |"
              f" {r['solve1']:14.2f} [{r['iters1']:2d}] | {r['solve_clarabel']:17.2f}"
              f" {r['solve_auto']:6.2f} {r['solve_clarabel'] / r['solve_auto']:5.1f}x |"
              f" {r['certify']:9.3f} | {r['total_auto']:7.2f} | {r['rss_mb']:8.0f}")
    print()
    print(" L | γ_opt     γ (back-off)  γ with Clarabel | max‖F‖ | max cond X | certificate")
    for r in rows:
        print(f"{r['L']:2d} | {r['gamma_opt']:.5f}  {r['gamma']:.5f} ({r['backoff']:.2f})"
              f"  {r['gamma_clarabel']:.5f}        | {r['gain']:6.1f} | {r['cond']:10.1f} |"
              f" {'passed' if r['passed'] else 'FAILED'}")
    if len(rows) >= 2:
        K = np.array([r["lmis"] for r in rows], float)
        print()
        print("measured scaling with the number of LMIs K (log-log slope):")
        for key, name in (("assembly", "assembly"), ("canon", "canonicalization"),
                          ("solve1", "Clarabel stage 1"), ("solve_clarabel", "Clarabel design"),
                          ("solve_auto", "IPM design"), ("certify", "certificate")):
            print(f"  {name:18s} ~ K^{_slope(K, [r[key] for r in rows]):.2f}")
        nv = [r for r in rows if "naive" in r]
        if len(nv) >= 2:
            print(f"  {'naive build':18s} ~ K^"
                  f"{_slope([r['lmis'] for r in nv], [r['naive'] for r in nv]):.2f}")


if __name__ == "__main__":
    main()
