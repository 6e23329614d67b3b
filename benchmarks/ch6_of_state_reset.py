"""The measured reason behind keeping the Markov output-feedback controller's state across
Markov-state changes (docs/results.md): re-runs the stored cases of the Chapter 6
output-feedback artifacts with the state v shared (the law as built, the controller form the
LMIs of Sect. 6.5 certify) and with v reset to zero whenever the Markov state changes.
Prints L2[x̃], E[τ] and the peak torque per joint of each variant.

Run: PYTHONPATH=. python benchmarks/ch6_of_state_reset.py [ARTIFACT ...]
     (default artifacts/ch6_apa_of.h5 artifacts/ch6_paa_pap_of.h5; a few seconds each)
"""

from __future__ import annotations

import sys
from contextlib import contextmanager

import numpy as np

import runtime
from runtime.laws.markov_robot import RobotMarkovOutputFeedback
from runtime.sim import run
from synth.show import stored_cases

DEFAULT = ("artifacts/ch6_apa_of.h5", "artifacts/ch6_paa_pap_of.h5")


@contextmanager
def reset_on_change():
    """Patch the law so that a change of Markov state zeroes the controller state first."""
    shared = RobotMarkovOutputFeedback.advance

    def advance(self, t, m):
        _, _, s = self.select(self.block, m)
        if s != getattr(self, "_previous_state", s):
            self.v = np.zeros_like(self.v)
        self._previous_state = s
        return shared(self, t, m)

    RobotMarkovOutputFeedback.advance = advance
    try:
        yield
    finally:
        RobotMarkovOutputFeedback.advance = shared


def report(path: str, variant: str) -> None:
    artifact = runtime.read_artifact(path)
    controller = runtime.controller_from_artifact(artifact)
    plant, cases = stored_cases(artifact)
    for name, scenario in cases:
        result = run(controller, plant, scenario)
        peak = np.max(np.abs(result.tau), axis=0)
        print(f"{path:28s} {name:28s} {variant:6s} L2 = {result.indexes['L2']:.4f}  "
              f"E[tau] = {result.indexes['E_tau']:.4f} N m s  peak |tau| = {np.round(peak, 2)} N m")


def main(paths: list[str]) -> None:
    for path in paths:
        report(path, "shared")
        with reset_on_change():
            report(path, "reset")


if __name__ == "__main__":
    main(sys.argv[1:] or list(DEFAULT))
