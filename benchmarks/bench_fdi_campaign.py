"""The detection campaign of Table 8.1 (Sect. 8.6.2) on a built ``fdi_cooperative`` artifact,
through ``synth.campaign.run_campaign`` (local processes, or a Dask cluster with --scheduler).

With ``--sets`` (``campaigns/ch8_table_8_1.yaml``): the book's three load/trajectory sets,
360 faulty runs (FSJF and LJF at the 6 joints, 5 paths × 6 fault times) and 15 fault-free
ones each; ``--max-runs`` keeps an evenly spaced subset of every set (the faulty and the
fault-free runs alike).  Without it: the design's own path, ``--times`` fault times per joint
and type and ``--fault-free`` runs.  Prints, per set, the rates of Table 8.1 and the wall
and CPU time; ``--json`` writes them to a file.

    PYTHONPATH=. python benchmarks/bench_fdi_campaign.py /tmp/fdi/ch8_fdi.h5 --sets campaigns/ch8_table_8_1.yaml
    PYTHONPATH=. python benchmarks/bench_fdi_campaign.py /tmp/fdi/ch8_fdi.h5 --times 3 --fault-free 3
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import time

import numpy as np

from runtime.artifact import read_artifact
from synth.campaign import run_campaign
from synth.kinds import KINDS
from synth.problems.fdi_campaign import campaign_jobs, load_campaign_sets, run_job, summarize


def _cpu() -> float:
    """CPU seconds of this process and its finished children."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                         resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _subset(jobs: list, limit: int | None) -> list:
    """``limit`` evenly spaced jobs of each kind (faulty, fault-free), in proportion."""
    if limit is None or limit >= len(jobs):
        return jobs
    faulty = [j for j in jobs if j.fault is not None]
    free = [j for j in jobs if j.fault is None]
    keep_free = max(1, round(limit * len(free) / len(jobs))) if free else 0
    pick = lambda items, k: [items[int(i)] for i in np.linspace(0, len(items) - 1, k).round()]  # noqa: E731
    return pick(faulty, limit - keep_free) + (pick(free, keep_free) if keep_free else [])


def misisolations(runs, n: int, arm_joints: int = 3) -> dict:
    """Of the detected runs not isolated: the shares declared with the right type (FSJF/LJF)
    but another joint, of those on the right arm, and with the wrong type."""
    wrong = [r for r in runs if r.detected and not r.isolated]
    if not wrong:
        return {"misisolated": 0}
    kind = lambda c: c // n            # noqa: E731  0 FSJF, 1 LJF
    joint = lambda c: c % n            # noqa: E731
    same_type = [r for r in wrong if kind(r.declared) == kind(r.true_class)]
    same_arm = [r for r in same_type
                if joint(r.declared) // arm_joints == joint(r.true_class) // arm_joints]
    return {"misisolated": len(wrong), "right_type_other_joint": len(same_type) / len(wrong),
            "right_type_same_arm": len(same_arm) / len(wrong),
            "wrong_type": 1.0 - len(same_type) / len(wrong)}


def run_set(name: str, jobs: list, args, n: int) -> dict:
    """One set through the campaign runner: its summary, failures and times."""
    wall, cpu = time.perf_counter(), _cpu()
    outcomes = run_campaign(run_job, jobs, workers=args.workers, scheduler=args.scheduler)
    wall, cpu = time.perf_counter() - wall, _cpu() - cpu
    failed = [o for o in outcomes if not o.ok]
    runs = [o.value for o in outcomes if o.ok]
    summary, wrong = summarize(runs), misisolations(runs, n)
    row = {"set": name, "runs": len(jobs), "failed": len(failed), "wall_s": wall, "cpu_s": cpu,
           **dataclasses.asdict(summary), **wrong}
    print(f"{name}: {len(jobs)} runs ({len(failed)} failed) in {wall:.1f} s wall, {cpu:.1f} s CPU; "
          f"detected {100 * summary.detected:.1f} %, isolated {100 * summary.isolated:.1f} %, "
          f"false alarms {summary.false_alarms} ({summary.fault_free_alarms} of the "
          f"{summary.fault_free} fault-free runs), "
          f"MTD {summary.mean_time_to_detection:.3f} s; not isolated {wrong}", flush=True)
    for o in failed[:3]:
        print(f"  failed: {o.label}: {o.error}: {o.message}")
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifact")
    parser.add_argument("--sets", default=None, help="campaign file of load/trajectory sets")
    parser.add_argument("--only", nargs="*", default=None, help="names of the sets to run")
    parser.add_argument("--max-runs", type=int, default=None, help="runs kept per set")
    parser.add_argument("--times", type=int, default=30, help="fault times per joint and type")
    parser.add_argument("--fault-free", type=int, default=15)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--json", default=None, help="write the per-set rows here")
    args = parser.parse_args()
    problem, _ = KINDS["fdi_cooperative"].load(read_artifact(args.artifact))
    design = problem.hybrid
    joints = range(design.chain.n)
    if args.sets:
        plans = [(s.name, s.jobs(args.artifact, joints, seed=10000 * k))   # seeds by file order
                 for k, s in enumerate(load_campaign_sets(args.sets, design))
                 if args.only is None or s.name in args.only]
    else:
        times = np.linspace(0.15 * design.duration, 0.75 * design.duration, args.times)
        plans = [("design path", campaign_jobs(args.artifact, joints, times,
                                               fault_free=args.fault_free))]
    rows = [run_set(name, _subset(jobs, args.max_runs), args, design.chain.n) for name, jobs in plans]
    if args.json:
        with open(args.json, "w", encoding="utf-8") as out:
            json.dump(rows, out, indent=1)


if __name__ == "__main__":
    main()
