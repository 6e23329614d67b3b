"""Benchmark: an LPV design built and verified by two source trees, alternated in fresh processes.

Where ``bench_lpv_ipm.py`` swaps the structured solver inside one process, this runs the
whole design of each tree (its ``synth`` package: solver, two-stage flow, certificate), so
that changes outside ``synth/solvers/sdp.py`` count too.  The trees are e.g. this worktree
and a baseline from ``git archive <commit> | tar -x -C /tmp/base``.  For each case and each
repeat, one fresh process per tree (alternating, so both see the same load) runs the design
and reports its CPU seconds (``time.process_time``, the figure to compare on a loaded
machine), wall seconds, peak resident set (VmHWM) and the design figures; the table gives
the best CPU and wall time of each tree, their ratio, the largest peak RSS, and how far the
second tree's γ, γ_opt, largest gain norm and condition number of X move from the first's.

Cases: ``sf:L`` is ``specs/ch3_lpv_sf.yaml`` with L points per axis (as in
``bench_lpv.spec_problem``); a path to an output-feedback spec (``kind: lpv_of``) is designed
as ``synth build`` does it, until certified, without its simulation.

Usage:  python benchmarks/bench_lpv_trees.py BASE_TREE NEW_TREE [--cases sf:5 sf:15
        specs/lpv_wu96.yaml] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

FIGURES = ("gamma", "gamma_opt", "max_gain_norm", "max_cond_X")

#: Run in the fresh process, with the tree on PYTHONPATH: one design, one JSON line.
CHILD = r"""
import json, os, sys, time
case, tree = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.join(tree, "benchmarks"))
if case.startswith("sf:"):
    from bench_lpv import spec_problem
    from synth.solvers.lpv_sf import lpv_state_feedback
    problem = spec_problem(int(case[3:]))
    design = lambda: lpv_state_feedback(problem.lpv, backoff=problem.options.backoff)
else:
    import yaml
    from synth.methods.lpv import read_lpv_of
    from synth.problems import lpv_design
    from synth.spec import parse_spec
    doc = yaml.safe_load(open(case).read())
    doc.pop("simulation", None)
    problem = read_lpv_of(parse_spec(yaml.safe_dump(doc), case))
    lpv_design._progress = lambda line: None
    design = lambda: lpv_design.solve_lpv_of(problem)
c0, t0 = time.process_time(), time.perf_counter()
d = design()
cpu, wall = time.process_time() - c0, time.perf_counter() - t0
cert = d.certificate
hwm = int(open("/proc/self/status").read().split("VmHWM:")[1].split()[0]) / 1024
print(json.dumps(dict(cpu=cpu, wall=wall, rss=hwm, gamma=d.gamma, gamma_opt=d.gamma_opt,
                      max_gain_norm=cert.max_gain_norm, max_cond_X=cert.max_cond_X,
                      passed=bool(cert.passed), status=list(d.stats.status))))
"""


def run(case: str, tree: Path) -> dict:
    """One design of ``case`` by ``tree`` in a fresh process."""
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1",
               OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD, case, str(tree)], env=env, cwd=tree,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--cases", nargs="+", default=["sf:5"])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    trees = (args.base.resolve(), args.new.resolve())
    rows = []
    for case in args.cases:
        path = Path(case)
        if not case.startswith("sf:"):
            case = str(path.resolve())
        best: list[dict] = [{}, {}]
        for _ in range(args.repeats):
            for k, tree in enumerate(trees):
                r = run(case, tree)
                b = best[k]
                b.update({f: r[f] for f in FIGURES + ("passed", "status")},
                         cpu=min(b.get("cpu", 1e9), r["cpu"]),
                         wall=min(b.get("wall", 1e9), r["wall"]),
                         rss=max(b.get("rss", 0.0), r["rss"]))
        rows.append((args.cases[len(rows)], best))
        print(f"{rows[-1][0]}: done, load average {os.getloadavg()[0]:.1f}", flush=True)
    print()
    print("case | base CPU s  wall s | new CPU s  wall s | ratio CPU  wall | peak RSS MB"
          " base, new | relative change: γ  γ_opt  max‖F‖  max cond X | certificate")
    for case, (b, n) in rows:
        moved = "  ".join(f"{abs(n[f] - b[f]) / abs(b[f]):.1e}" for f in FIGURES)
        print(f"{case} | {b['cpu']:.3f} {b['wall']:.3f} | {n['cpu']:.3f} {n['wall']:.3f} |"
              f" {b['cpu'] / n['cpu']:.2f} {b['wall'] / n['wall']:.2f} |"
              f" {b['rss']:.0f}, {n['rss']:.0f} | {moved} |"
              f" {'passed' if n['passed'] else 'FAILED'}")
    for case, (b, n) in rows:
        print(f"{case}: statuses base {b['status']}\n{' ' * len(case)}           new {n['status']}")


if __name__ == "__main__":
    main()
