"""Kinds hinf/h2 end to end: spec → artifact → verify → runtime law, against independent references."""

import numpy as np
import pytest
import scipy.linalg as sla

import runtime
from runtime.laws.base import Measurement
from runtime.robots import PlanarArm
from synth.build import build
from synth.cli import main
from synth.lti import StateSpace, lft
from synth.plant import Plant
from synth.robot_spec import preset_parameters

EXPLICIT = """\
kind: {kind}
name: {name}
plant:
  A: [[-1, 2], [0, -3]]
  B: [[1, 0, 0], [0, 1, 1]]
  C: [[1, 0], [0, 1], [0, 0], [1, 1]]
  D: [[0, 0, 0], [0, 0, 0], [0, 0, 1], [0, 1, 0]]
  nmeas: 1
  ncon: 1
"""


def _write(tmp_path, kind, name):
    path = tmp_path / f"{name}.yaml"
    path.write_text(EXPLICIT.format(kind=kind, name=name))
    return path


def test_h2_limit_matches_slicot_h2_optimum_on_a_plant_with_finite_h2_norm(tmp_path):
    """The certified H2 norm is the optimum SLICOT's SB10HD (python-control h2syn) reaches,
    its closed loop's norm taken from the controllability Gramian, ‖T‖₂² = tr(C W Cᵀ)."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    report = build(_write(tmp_path, "h2", "explicit_h2"), tmp_path / "out")
    assert report.passed
    art = runtime.read_artifact(report.artifact)
    cert = art.root.get("certificate").attrs
    assert bool(cert["check_h2_limit_matches_direct"])
    P = art.root.get("problem/P")
    K = control.h2syn(control.ss(*(P.items[m] for m in "ABCD")), 1, 1)
    cl = lft(Plant(*(P.items[m] for m in "ABCD"), nmeas=1, ncon=1), StateSpace(K.A, K.B, K.C, K.D))
    gramian = sla.solve_continuous_lyapunov(cl.A, -cl.B @ cl.B.T)
    assert float(cert["h2_norm"]) == pytest.approx(np.sqrt(np.trace(cl.C @ gramian @ cl.C.T)), rel=1e-6)


def test_hinf_explicit_plant_against_python_control(tmp_path):
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    report = build(_write(tmp_path, "hinf", "explicit_hinf"), tmp_path / "out")
    art = runtime.read_artifact(report.artifact)
    P = art.root.get("problem/P")
    sys = control.ss(*(P.items[m] for m in "ABCD"))
    _, closed, gamma_slycot, _ = control.hinfsyn(sys, 1, 1)
    achieved_slycot = control.system_norm(closed, p="inf")
    gamma = float(art.root.get("solution").attrs["gamma"])
    assert gamma <= float(art.root.get("solution").attrs["gamma_bound"]) * (1 + 1e-6)
    assert gamma <= achieved_slycot * (1 + 1e-2)          # the spec's default rtol
    assert main(["verify", report.artifact]) == 0


def test_runtime_computed_torque_law_matches_eq_2_3_2_4():
    """The loaded Chapter 2 controller applies τ = M̂(q)(q̈ᵈ + K_p e + K_d ė − u) + b̂(q, q̇)."""
    controller = runtime.load("artifacts/ch2_hinf.h5")
    art = runtime.read_artifact("artifacts/ch2_hinf.h5")
    Kd_sys = {m: art.root.get(f"solution/Kd/{m}") for m in "ABCD"}
    Kp, Kv = (art.root.get(f"problem/computed_torque/{m}") for m in ("Kp", "Kd"))
    robot = PlanarArm.from_dict(preset_parameters("uarm"))
    rng = np.random.default_rng(3)
    controller.reset()
    x = np.zeros(Kd_sys["A"].shape[0])
    for k in range(5):
        q, qd, qr, qdr, qddr = (rng.normal(size=3) * 0.3 for _ in range(5))
        e, ed = qr - q, qdr - qd
        y = 100.0 * e
        u = Kd_sys["C"] @ x + Kd_sys["D"] @ y
        x = Kd_sys["A"] @ x + Kd_sys["B"] @ y
        expected = robot.mass_matrix(q) @ (qddr + Kp @ e + Kv @ ed - u) + robot.bias_torque(q, qd)
        got = controller.step(k * controller.dt, Measurement(q, qd, qr, qdr, qddr)).u
        assert np.allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_stored_simulation_reruns_identically():
    from synth.show import stored_cases
    from runtime.sim import run

    art = runtime.read_artifact("artifacts/ch2_hinf.h5")
    plant, cases = stored_cases(art)
    name, scenario = cases[0]
    result = run(runtime.controller_from_artifact(art), plant, scenario)
    assert result.indexes["L2"] == pytest.approx(float(art.root.get(f"simulation/{name}").attrs["L2"]), rel=1e-12)


def test_weight_conditions_2_12_2_13_hold_on_the_book_design():
    cert = runtime.read_artifact("artifacts/ch2_hinf.h5").root.get("certificate")
    # ‖W_e S‖∞ ≤ γ < 1 on the d → z_e channel implies (2.12); check the stored curves directly.
    assert np.all(cert.items["S_sigma"] <= cert.items["We_inv"])
    assert np.all(cert.items["T_sigma"] <= cert.items["Wdelta_inv"])
    assert float(cert.attrs["S_weight_ratio"]) <= float(runtime.read_artifact("artifacts/ch2_hinf.h5")
                                                         .root.get("solution").attrs["gamma"]) * (1 + 1e-6)
