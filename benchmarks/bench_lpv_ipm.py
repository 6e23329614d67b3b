"""Benchmark: the Sect. 3.5.3 LPV designs, the structured IPM against its previous version.

The problem is specs/ch3_lpv_sf.yaml with L points per scheduling axis (L² grid points × 4
rate vertices of (3.31) plus L² positivity LMIs).  For each L, in one fresh process, the whole
design of ``lpv_state_feedback`` (assembly, both stages, the refined-grid certificate: "built
and verified") runs with the previous structured method (``benchmarks/previous_sdp.py``, the
baseline) and with today's (``synth.solvers.sdp``), interleaved, ``--repeats`` times each; the
figures are the best wall and CPU (``time.process_time``) seconds of each, their ratio, and how
far today's γ, γ_opt, largest gain norm and condition number of X move from the baseline's
(relative).  Peak memory is measured in a second fresh process that runs today's design only:
VmHWM and ru_maxrss.  Up to ``--clarabel-max-L`` the design also runs with Clarabel
(``solver="clarabel"``) and its γ is the reference of the last table.

``--L 0`` is the output-feedback design of specs/ch3_lpv_of_hat.yaml as written (Sect. 3.4.2
with the constant controller hat, L = 5), run as ``synth build`` runs it (until certified);
there a third variant, today's method without its early stop of a back-off solve whose
margin is too small for its point (``rescale``: the solve is run to the end, then re-solved,
as before), is interleaved too and compared in a last table.

Usage:  python benchmarks/bench_lpv_ipm.py [--L 5 15] [--repeats 3] [--clarabel-max-L 5]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import concurrent.futures as cf  # noqa: E402
import multiprocessing as mp  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

FIGURES = ("gamma", "gamma_opt", "max_gain_norm", "max_cond_X")
OF_SPEC = Path(__file__).resolve().parent.parent / "specs" / "ch3_lpv_of_hat.yaml"


def _solved_to_the_end(*args, rescale=None, **kwargs):
    """Today's ``sdp.minimize`` without the early stop (``rescale`` ignored)."""
    from synth.solvers import sdp
    return sdp.minimize(*args, **kwargs)


def _design(L: int, which: str):
    """One design at L points per axis (L = 0: the output-feedback spec OF_SPEC as written,
    designed as ``synth build`` does, until certified): (design, wall s, CPU s)."""
    import dataclasses

    import synth.solvers.lmi_core as lmi_core
    from bench_lpv import spec_problem
    from synth.methods.lpv import read_lpv_of
    from synth.problems.lpv_design import solve_lpv_of
    from synth.solvers.lpv_sf import lpv_state_feedback
    from synth.spec import parse_spec

    import previous_sdp
    from synth.solvers import sdp
    solver = "clarabel" if which == "clarabel" else "auto"
    if L == 0:
        problem = read_lpv_of(parse_spec(OF_SPEC.read_text(), str(OF_SPEC)))
        problem = dataclasses.replace(problem, options=dataclasses.replace(problem.options,
                                                                           solver=solver))
    else:
        problem = spec_problem(L)
    lmi_core.minimize = {"previous": previous_sdp.minimize,
                         "to_the_end": _solved_to_the_end}.get(which, sdp.minimize)
    t0, c0 = time.perf_counter(), time.process_time()
    if L == 0:
        design = solve_lpv_of(problem)
    else:
        design = lpv_state_feedback(problem.lpv, backoff=problem.options.backoff, solver=solver)
    return design, time.perf_counter() - t0, time.process_time() - c0


def _figures(design) -> dict:
    cert = design.certificate
    return dict(gamma=design.gamma, gamma_opt=design.gamma_opt,
                max_gain_norm=cert.max_gain_norm, max_cond_X=cert.max_cond_X,
                passed=bool(cert.passed), status="/".join(design.stats.status))


def timing_case(L: int, repeats: int, clarabel: bool) -> dict:
    """Interleaved previous/today designs (and Clarabel once), in this fresh process."""
    out = {"L": L}
    variants = ("previous", "today") + (("to_the_end",) if L == 0 else ())
    for which in variants:
        out[which] = dict(wall=float("inf"), cpu=float("inf"))
    for _ in range(repeats):
        for which in variants:
            design, wall, cpu = _design(L, which)
            rec = out[which]
            rec.update(_figures(design), wall=min(rec["wall"], wall), cpu=min(rec["cpu"], cpu),
                       lmis=design.stats.n_lmis)
    if clarabel:
        design, wall, cpu = _design(L, "clarabel")
        out["clarabel"] = dict(_figures(design), wall=wall, cpu=cpu)
    return out


def memory_case(L: int) -> dict:
    """Today's design alone: peak resident set of this fresh process (MB)."""
    _design(L, "today")
    status = Path("/proc/self/status").read_text()
    hwm = int(status.split("VmHWM:")[1].split()[0]) / 1024
    return dict(vmhwm=hwm, maxrss=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def _fresh(fn, *args):
    with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as ex:
        return ex.submit(fn, *args).result()


def _relative_changes(now: dict, before: dict) -> str:
    """|now − before| / |before| of each of :data:`FIGURES`, side by side."""
    return "  ".join(f"{abs(now[k] - before[k]) / abs(before[k]):.1e}" for k in FIGURES)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, nargs="+", default=[5, 15])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clarabel-max-L", type=int, default=5)
    args = ap.parse_args()
    rows = []
    for L in args.L:
        r = _fresh(timing_case, L, args.repeats, 0 < L <= args.clarabel_max_L)
        r.update(_fresh(memory_case, L))
        rows.append(r)
        print(f"L={L}: done, load average {os.getloadavg()[0]:.1f}", flush=True)
    print()
    print(" L  LMIs | previous wall s  CPU s | today wall s  CPU s | ratio wall  CPU |"
          " peak RSS MB (VmHWM)")
    for r in rows:
        p, t = r["previous"], r["today"]
        print(f"{r['L']:2d} {t['lmis']:5d} | {p['wall']:15.3f} {p['cpu']:6.3f} |"
              f" {t['wall']:12.3f} {t['cpu']:6.3f} | {p['wall'] / t['wall']:10.2f}"
              f" {p['cpu'] / t['cpu']:4.2f} | {r['maxrss']:7.0f} ({r['vmhwm']:.0f})")
    print()
    print(" L | γ today     γ_opt today | relative change against the previous method:"
          " γ  γ_opt  max‖F‖  max cond X | certificate")
    for r in rows:
        p, t = r["previous"], r["today"]
        moved = _relative_changes(t, p)
        print(f"{r['L']:2d} | {t['gamma']:.8f}  {t['gamma_opt']:.8f} | {moved} |"
              f" {'passed' if t['passed'] else 'FAILED'} ({t['status']})")
    ended = [r for r in rows if "to_the_end" in r]
    if ended:
        print()
        print(" L | solved to the end wall s  CPU s | today's ratio wall  CPU | relative change:"
              " γ  γ_opt  max‖F‖  max cond X | statuses (solved to the end)")
        for r in ended:
            e, t = r["to_the_end"], r["today"]
            moved = _relative_changes(t, e)
            print(f"{r['L']:2d} | {e['wall']:23.3f} {e['cpu']:6.3f} |"
                  f" {e['wall'] / t['wall']:18.2f} {e['cpu'] / t['cpu']:4.2f} | {moved} |"
                  f" {e['status']}")
    ref = [r for r in rows if "clarabel" in r]
    if ref:
        print()
        print(" L | Clarabel γ_opt  wall s | today γ_opt | relative difference of γ_opt, γ")
        for r in ref:
            c, t = r["clarabel"], r["today"]
            print(f"{r['L']:2d} | {c['gamma_opt']:.8f}  {c['wall']:7.2f} | {t['gamma_opt']:.8f} |"
                  f" {abs(t['gamma_opt'] - c['gamma_opt']) / c['gamma_opt']:.1e}"
                  f"  {abs(t['gamma'] - c['gamma']) / c['gamma']:.1e}")


if __name__ == "__main__":
    main()
