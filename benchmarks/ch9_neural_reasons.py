"""The measured reasons behind the Sect. 9.8 comparison in docs/results.md: the neural designs
of specs/ch9_neural_arc_*.yaml re-simulated with one change each (no adaptation, S = 1e12;
no disturbances; the load starting on the arc; ρ = 0.01 and 0.9), and the game-theory design
of specs/ch9_game_arc_*.yaml (γ = 4, Q1 = 10 I, Q2 = R = I, K_i = 0.9) on the same arc, load
and disturbances (Table 9.5/9.6's game rows).  Prints one line per variant.

Run: PYTHONPATH=. python benchmarks/ch9_neural_reasons.py   (about two minutes)
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import yaml

from runtime.laws.cooperative_robust import GameMotion
from runtime.sim import run
from synth.kinds import KINDS
from synth.spec import parse_spec

ROOT = Path(__file__).resolve().parents[1]


def _read(data: dict):
    kind = KINDS[data["kind"]]
    return kind, kind.read_problem(parse_spec(yaml.safe_dump(data), "variant.yaml"))


def neural(data: dict) -> dict:
    kind, problem = _read(data)
    (_, scenario), = problem.simulation.cases
    result = run(problem.law(), problem.simulation.plant, scenario)
    return kind.indexes(problem, kind.solve(problem), problem.simulation.plant, result)


def game_on_the_arc(game_spec: str) -> dict:
    """The game design of ``specs/{game_spec}.yaml`` (Table 9.5/9.6's game rows)."""
    kind, problem = _read(yaml.safe_load((ROOT / "specs" / f"{game_spec}.yaml").read_text()))
    solution = kind.solve(problem)
    (_, scenario), = problem.simulation.cases
    result = run(problem.setup.law(GameMotion(solution.T0, solution.R)), problem.simulation.plant,
                 scenario)
    return kind.indexes(problem, solution, problem.simulation.plant, result)


def _line(name: str, label: str, i: dict) -> None:
    print(f"{name:24s} {label:34s} L2 = {i['L2']:.4g}  E_tau = {i['E_tau']:.4g} N m s  "
          f"E_hos = {i['E_hos']:.4g} N s  max error {1e3 * i['max_position_error_m']:.3g} mm")


def main() -> None:
    y0 = 0.08 + np.sqrt(0.26**2 - 0.14**2)
    for name, game in (("ch9_neural_arc_full", "ch9_game_arc_full"),
                       ("ch9_neural_arc_passive", "ch9_game_arc_passive")):
        base = yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
        variants = [("as specified", base)]
        for label, path, value in (("no adaptation (S = 1e12)", ("network", "S"), 1e12),
                                   ("start on the arc", ("path", "start"), [0.10, float(y0), 0.0]),
                                   ("rho = 0.01", ("network", "rho"), 0.01),
                                   ("rho = 0.9", ("network", "rho"), 0.9)):
            data = copy.deepcopy(base)
            data[path[0]][path[1]] = value
            variants.append((label, data))
        quiet = copy.deepcopy(base)
        del quiet["simulation"]["disturbance"]
        variants.append(("no disturbance", quiet))
        for label, data in variants:
            _line(name, label, neural(data))
        _line(name, f"game theory ({game})", game_on_the_arc(game))


if __name__ == "__main__":
    main()
