"""The measured reasons behind the quasi-LPV and game rows of Tables 9.5–9.6 in
docs/results.md: specs/ch9_{lpv,game}_arc_{full,passive}.yaml designed once and simulated as
specified and without the disturbances τ_d1, τ_d2, with L2[x̃] split into its parts (the load
position error in m, the orientation error in rad, and the rate errors), E[τ], E[h_os], and
the largest position (mm) and orientation (deg) errors.

Run: PYTHONPATH=. python benchmarks/ch9_arc_reasons.py   (about two minutes: two LMI solves)
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import yaml

from runtime.indexes import l2_error
from runtime.laws.cooperative_robust import GameMotion
from runtime.sim import run
from synth.kinds import KINDS
from synth.methods.cooperative_robust import lpv_motion
from synth.problems.cooperative_hybrid import load_series
from synth.spec import parse_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = ("ch9_lpv_arc_full", "ch9_game_arc_full", "ch9_lpv_arc_passive", "ch9_game_arc_passive")


def parts(problem, plant, result) -> dict:
    """L2 of the position, orientation and rate parts of x̃ over the path's duration."""
    s = load_series(plant, problem.setup.path(), result.t, result.q, result.qd, result.tau)
    error, rate = s.pose - s.pose_ref, s.rate - s.rate_ref
    horizon = min(problem.setup.duration, float(result.t[-1]))
    return {"L2_position": l2_error(s.t, error[:, :2], horizon),
            "L2_orientation": l2_error(s.t, error[:, 2:], horizon),
            "L2_rates": l2_error(s.t, rate, horizon)}


def main() -> None:
    for name in SPECS:
        data = yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
        kind = KINDS[data["kind"]]
        problem = kind.read_problem(parse_spec(yaml.safe_dump(data), f"{name}.yaml"))
        solution = kind.solve(problem)
        motion = (GameMotion(solution.T0, solution.R) if data["kind"] == "cooperative_game"
                  else lpv_motion(problem, solution))
        plant = problem.simulation.plant
        (_, scenario), = problem.simulation.cases
        for label, case in (("as specified", scenario),
                            ("no disturbance", dataclasses.replace(scenario, disturbance=None))):
            result = run(problem.setup.law(motion), plant, case)
            i = kind.indexes(problem, solution, plant, result)
            p = parts(problem, plant, result)
            print(f"{name:21s} {label:15s} L2 {i['L2']:.5f} (position {p['L2_position']:.5f}, "
                  f"orientation {p['L2_orientation']:.5f}, rates {p['L2_rates']:.5f})  "
                  f"E_tau {i['E_tau']:.4f}  E_hos {i['E_hos']:.4f}  max error "
                  f"{1e3 * i['max_position_error_m']:.3f} mm {i['max_orientation_error_deg']:.3f} deg",
                  flush=True)


if __name__ == "__main__":
    main()
