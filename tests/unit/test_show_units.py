"""``synth show`` prints points and rates of ρ in the units the spec gave them (degrees)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

import runtime
from synth.show import describe, scheduling_units

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def _line(text, key):
    return next(line for line in text.splitlines() if line.strip().startswith(key + " "))


@pytest.mark.parametrize("name", ["ch3_lpv_sf", "ch3_lpv_of"])
def test_points_of_angles_are_printed_in_degrees(name):
    art = runtime.read_artifact(ARTIFACTS / f"{name}.h5")
    spec = yaml.safe_load(Path(__file__).resolve().parents[2].joinpath("specs", f"{name}.yaml").read_text())
    assert all(e["unit"] == "deg" for e in spec["scheduling"])
    names = [e["name"] for e in spec["scheduling"]]
    text = describe(art)
    cert = art.root.get("certificate").items
    for key in ("worst_point", "frozen_bound_point"):
        if key not in cert:
            continue
        expected = ", ".join(f"{n} = {d:.6g} deg" for n, d in zip(names, cert[key] * 180 / np.pi))
        assert _line(text, key).split(None, 1)[1] == expected
        lo, hi = spec["scheduling"][0]["range"]           # inside the spec's range, in degrees
        for part in expected.split(", "):
            assert lo - 1e-9 <= float(part.split(" = ")[1].split()[0]) <= hi + 1e-9
    rate = _line(text, "worst_rate").split(None, 1)[1]
    assert rate == ", ".join(f"{n}' = {d:.6g} deg/s" for n, d in zip(names, cert["worst_rate"] * 180 / np.pi))
    assert "0.523599" not in text                        # no radians left for these points


def test_radians_stay_radians_where_the_spec_gave_radians():
    art = runtime.read_artifact(ARTIFACTS / "lpv_wu96.h5")
    assert scheduling_units(art) == [("rho", "rad")]
    assert _line(describe(art), "frozen_bound_point").endswith("rho = -3.14159 rad")


def test_no_scheduling_no_change():
    art = runtime.read_artifact(ARTIFACTS / "ch2_hinf.h5")
    assert scheduling_units(art) is None
