"""What the stabilizability/detectability test reports (synth.solvers.riccati._check_plant)."""

import re
from pathlib import Path

import numpy as np
import pytest

from synth.cli import main
from synth.errors import NotDetectableError, NotStabilizableError
from synth.plant import Plant
from synth.solvers.riccati import hinfsyn

SPECS = Path(__file__).resolve().parents[2] / "specs"


def _plant(A, B1, B2, C1, C2, D12, D21):
    A, B1, C1 = np.atleast_2d(A), np.atleast_2d(B1), np.atleast_2d(C1)
    return Plant.from_blocks(A, B1, B2, C1, C2, np.zeros((C1.shape[0], B1.shape[1])), D12, D21)


def test_a_gain_of_1e300_is_reported_as_too_badly_scaled_not_as_a_stable_culprit(tmp_path, capsys):
    """specs/ch2_hinf.yaml with Kp = 1e300: every mode fails the test at that scale; the message
    must not name a mode with Re λ < 0 as unstable."""
    text = re.sub(r"(?m)^(\s*Kp:).*$", r"\1 1.0e300", (SPECS / "ch2_hinf.yaml").read_text())
    spec = tmp_path / "ch2_hinf.yaml"
    spec.write_text(text)
    assert main(["build", str(spec), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "too badly scaled to decide" in err and "(A, B2)" in err
    assert "Re λ ≥ 0" not in err
    assert not (tmp_path / "out" / "ch2_hinf.h5").exists()


def test_the_least_stable_unreachable_mode_is_the_culprit():
    # both modes unreachable from u; λ = −1e−14 is marginal only by tolerance, λ = 2 is unstable
    P = _plant([[-1e-14, 0], [0, 2.0]], [[1, 0], [1, 0]], [[0], [0]], [[1, 1], [0, 0]], [[1, 1]],
               [[0], [1]], [[0, 1]])
    with pytest.raises(NotStabilizableError, match=r"λ = 2 \(Re λ ≥ 0\)"):
        hinfsyn(P)


def test_a_mode_counted_by_tolerance_says_so():
    # x1' = −1e−14 x1 unreachable, x2 stable and reachable: a marginal mode, said as such
    P = _plant([[-1e-14, 0], [0, -1.0]], [[1, 0], [1, 0]], [[0], [1]], [[1, 1], [0, 0]], [[1, 1]],
               [[0], [1]], [[0, 1]])
    with pytest.raises(NotStabilizableError) as info:
        hinfsyn(P)
    msg = str(info.value)
    assert "λ = -1e-14" in msg and "within the test's tolerance" in msg and "Re λ ≥ 0" not in msg


def test_detectability_reports_the_unstable_mode():
    P = _plant([[-1, 0], [0, 1.0]], [[1, 0], [1, 0]], [[1], [1]], [[1, 1], [0, 0]], [[1, 0]],
               [[0], [1]], [[0, 1]])
    with pytest.raises(NotDetectableError, match=r"\(C2, A\) is not detectable: the mode λ = 1 \(Re λ ≥ 0\)"):
        hinfsyn(P)
