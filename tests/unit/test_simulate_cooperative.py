"""``synth simulate`` on closed-chain artifacts: the runtime's re-run of every stored case
prints one line per case, with the E[τ] the build stored (the closed chain's runtime run
has no L2[x̃]: that index is the kind's load-space one, so it used to raise KeyError)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import runtime
from synth.cli import main

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


@pytest.mark.parametrize("name", ["ch7_hybrid_disc", "ch9_game_full"])
def test_simulate_reprints_the_stored_torque_effort(name, capsys):
    path = ARTIFACTS / f"{name}.h5"
    simulation = runtime.read_artifact(path).root.get("simulation")
    stored = {case: float(group.attrs["E_tau"]) for case, group in simulation.items.items()
              if hasattr(group, "attrs") and group.has("scenario")}
    assert main(["simulate", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    printed = {}
    for line in lines:
        match = re.match(r"(\S+)\s+E\[tau\] = ([0-9.]+) N m s", line)
        assert match, line
        printed[match.group(1)] = float(match.group(2))
    assert printed.keys() == stored.keys()
    for case, value in stored.items():
        assert printed[case] == pytest.approx(value, abs=5e-5), case
