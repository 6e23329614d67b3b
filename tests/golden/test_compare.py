"""The golden comparison reports the regressions it exists for, on in-memory copies of goldens.

A golden compared with itself gives no mismatch; a γ moved by 1e-3 relative, an L2 index by
1 %, a flipped check, a controller scaled by 1e-3 and a missing index are each reported, with
the tolerances the golden test uses.  Extra datasets and attributes of a simulation case
(logs a later change adds) are not mismatches.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from compare import compare_artifacts
from test_golden import TOLERANCES

from runtime.artifact import read_artifact

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def golden(name: str):
    return read_artifact(ARTIFACTS / f"{name}.h5", allow_unverified=True)


def edited(artifact, path: str, key: str, change):
    """A deep copy of ``artifact`` with attribute ``key`` of group ``path`` replaced by change(old)."""
    copy_ = dataclasses.replace(artifact, root=copy.deepcopy(artifact.root))
    attrs = copy_.root.get(path).attrs
    attrs[key] = np.asarray(change(attrs[key]))
    return copy_


def mismatches(new, old):
    return compare_artifacts(new, old, TOLERANCES[old.kind])


@pytest.mark.parametrize("name", ["ch2_hinf", "ch3_game_mixed", "ch4_neural", "ch3_lpv_sf", "lpv_wu96"])
def test_a_golden_matches_itself(name):
    assert mismatches(golden(name), golden(name)) == []


@pytest.mark.parametrize("name, path, key", [
    ("ch2_hinf", "solution", "gamma"), ("ch2_hinf", "certificate", "hinf_norm"),
    ("ch3_game_hinf", "solution", "gamma"), ("ch4_adaptive", "certificate", "gamma_min"),
    ("ch3_lpv_sf", "solution", "gamma"), ("ch3_lpv_of", "certificate", "gamma_certified"),
    ("lpv_wu96", "solution", "gamma"),
])
def test_a_gamma_moved_by_1e_3_is_reported(name, path, key):
    old = golden(name)
    found = mismatches(edited(old, path, key, lambda v: v * (1 + 1e-3)), old)
    assert len(found) == 1 and found[0].startswith(f"{path}.{key}: "), found


@pytest.mark.parametrize("name", ["ch2_h2", "ch3_game_mixed", "ch4_neural", "ch3_lpv_of_hat"])
@pytest.mark.parametrize("key", ["L2", "E_tau"])
def test_an_index_moved_by_one_percent_is_reported(name, key):
    old = golden(name)
    found = mismatches(edited(old, "simulation/with_disturbance", key, lambda v: v * 1.01), old)
    assert found == [f"simulation/with_disturbance.{key}: {float(old.root.get('simulation/with_disturbance').attrs[key]) * 1.01:.10g}"
                     f" vs golden {float(old.root.get('simulation/with_disturbance').attrs[key]):.10g} "
                     f"(rtol {TOLERANCES[old.kind].indexes:g})"]


@pytest.mark.parametrize("name, key", [("ch2_hinf", "check_norm_within_gamma"), ("ch3_lpv_of", "check_lmis_negative"),
                                       ("ch3_game_h2", "passed")])
def test_a_flipped_check_is_reported(name, key):
    old = golden(name)
    found = mismatches(edited(old, "certificate", key, lambda v: not bool(v)), old)
    assert found == [f"certificate.{key}: False vs golden True"]


def test_a_changed_controller_is_reported():
    old = golden("ch2_hinf")
    new = dataclasses.replace(old, root=copy.deepcopy(old.root))
    new.root.get("solution/K").items["D"] = old.array("solution/K/D") * (1 + 1e-3)
    new.root.get("solution/K").items["C"] = old.array("solution/K/C") * (1 + 1e-3)
    found = mismatches(new, old)
    assert found and all(line.startswith("solution.K(j") for line in found)


def test_extra_case_data_is_ignored_and_a_missing_index_reported():
    old = golden("ch3_game_hinf")
    new = dataclasses.replace(old, root=copy.deepcopy(old.root))
    case = new.root.get("simulation/with_disturbance")
    case.items["mode"] = np.zeros(case.items["t"].shape)           # a later change's logs
    case.attrs["alarms"] = np.int64(0)
    case.attrs["brake_time"] = np.float64(1.5)
    assert mismatches(new, old) == []
    del case.attrs["J1"]
    assert mismatches(new, old) == ["simulation/with_disturbance.J1: missing"]
    del new.root.get("simulation").items["without_disturbance"]
    assert "simulation/without_disturbance: missing" in mismatches(new, old)


def test_a_new_or_missing_certificate_figure_is_reported():
    old = golden("ch2_h2")
    new = dataclasses.replace(old, root=copy.deepcopy(old.root))
    new.root.get("certificate").attrs["new_margin"] = np.float64(1.0)
    del new.root.get("certificate").attrs["grid_peak"]
    assert mismatches(new, old) == ["certificate.new_margin: not in golden", "certificate.grid_peak: missing"]


def test_rounding_level_residuals_are_compared_absolutely():
    old = golden("ch3_game_mixed")
    assert mismatches(edited(old, "certificate", "residual_3_21", lambda v: v * 3), old) == []
    found = mismatches(edited(old, "certificate", "residual_3_21", lambda v: v + 1e-9), old)
    assert len(found) == 1 and "atol" in found[0]
