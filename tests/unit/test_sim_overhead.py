"""What the last pass on the loop's overhead changed, against references it does not run.

- The cyclic collector is off during ``runtime.sim.run`` and in its previous state after it
  (the reference is ``gc.isenabled()`` read by the controller and after the run).
- A float law's torque reaches the loop as its list (``GuardedLaw.output_floats``): equal bit
  for bit to ``step``'s command, and, with a torque limit (the clipped path), the run equals
  the general loop's run of a wrapper stepped with Measurements, logs included.
- The run equals the loop before issue 14 (``benchmarks/previous_sim.previous_run``: numpy
  arrays, the checked LU forward dynamics) to rounding.
- Building or loading a Chapter 2 design imports neither the explicit-plant simulation and the
  LPV laws nor the closed chain; a noise-free run does not import ``numpy.random``.
"""

import dataclasses
import gc
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.laws.base import Command, Measurement
from runtime.laws.lti import ComputedTorqueLaw
from runtime.sim import _float_step, run
from synth.show import stored_cases
from tests.unit.unguarded import Wrapped

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "artifacts"
sys.path.insert(0, str(ROOT / "benchmarks"))
from previous_sim import previous_run  # noqa: E402


def stored(name="ch2_hinf", duration=0.3):
    art = runtime.read_artifact(ARTIFACTS / f"{name}.h5")
    plant, cases = stored_cases(art)
    scenario = dataclasses.replace(dict(cases)["with_disturbance"], duration=duration,
                                   index_horizon=duration)
    return art, plant, scenario


class Probe:
    """A constant command that records whether the collector was on at each sample."""

    def __init__(self, n, dt, diverge_at=None):
        self.n, self.dt, self.seen, self.diverge_at = n, dt, [], diverge_at

    def reset(self):
        self.seen.clear()

    def step(self, t, m):
        self.seen.append(gc.isenabled())
        value = np.inf if self.diverge_at is not None and t >= self.diverge_at else 0.0
        return Command(np.full(self.n, value))


@pytest.mark.parametrize("enabled", [True, False])
def test_the_collector_is_off_during_a_run_and_as_before_after_it(enabled):
    _, plant, scenario = stored(duration=0.02)
    probe = Probe(plant.n, scenario.dt)
    was = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        run(probe, plant, scenario)
        assert probe.seen and not any(probe.seen)
        assert gc.isenabled() is enabled
        with pytest.raises(FloatingPointError, match="non-finite"):
            run(Probe(plant.n, scenario.dt, diverge_at=0.01), plant, scenario)
        assert gc.isenabled() is enabled
    finally:
        (gc.enable if was else gc.disable)()


class ListCommand(Probe):
    """A controller (not a GuardedLaw) whose command's u is a plain list."""

    def step(self, t, m):
        return Command([0.0, float("nan") if t >= 0.01 else 0.0, 0.0])


def test_a_list_torque_from_an_unguarded_controller_is_still_checked():
    _, plant, scenario = stored(duration=0.02)
    with pytest.raises(FloatingPointError, match=r"non-finite or mis-shaped torque at t = 0\.0100 s"):
        run(ListCommand(plant.n, scenario.dt), plant, scenario)


def test_output_floats_gives_steps_torque_as_its_list_bit_for_bit():
    art, _, _ = stored()
    law, reference = (runtime.controller_from_artifact(art) for _ in range(2))
    rng = np.random.default_rng(4)
    law.reset(), reference.reset()
    for k in range(50):
        m = Measurement(*(0.05 * rng.standard_normal((5, 3))))
        u, status = law.output_floats(k * law.dt, tuple(getattr(m, f).tolist() for f in
                                                          ("q", "qd", "q_ref", "qd_ref", "qdd_ref")))
        want = reference.step(k * law.dt, m)
        assert type(u) is list and np.array_equal(np.array(u), want.u) and status == want.status
        assert np.array_equal(law.outer.state, reference.outer.state)     # the same commit


def limited_law(art):
    law = runtime.controller_from_artifact(art)
    return ComputedTorqueLaw(law.robot, law.Kp, law.Kd, law.output_scale, law.outer,
                             torque_limit=np.array([0.008, 0.003, 0.002]))


def test_a_clipped_float_law_runs_as_the_general_loop_bit_for_bit():
    art, plant, scenario = stored(duration=0.4)
    law = limited_law(art)
    assert _float_step(law, plant.n) is not law.output_floats       # the clipped path
    fast, general = run(law, plant, scenario), run(Wrapped(limited_law(art)), plant, scenario)
    assert fast.logs["saturated"].max() >= 1                        # the limit acted
    for name in ("q", "qd", "tau", "tau_command", "tau_disturbance"):
        assert np.array_equal(getattr(fast, name), getattr(general, name)), name
    assert fast.logs.keys() == general.logs.keys()
    for key in fast.logs:
        assert np.array_equal(fast.logs[key], general.logs[key], equal_nan=True), key
    assert fast.indexes == general.indexes


def test_the_run_equals_the_loop_before_issue_14_to_rounding():
    art, plant, scenario = stored(duration=0.6)
    now = run(runtime.controller_from_artifact(art), plant, scenario)
    before = previous_run(runtime.controller_from_artifact(art), plant, scenario)
    for name in ("q", "qd", "tau"):
        a, b = getattr(now, name), getattr(before, name)
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), name
    assert np.abs(now.q - now.q[0]).max() > 5e-3                   # the arm moved


#: In a fresh process: the modules the CLI's build path and a runtime run pull in.
PROBE = """
import json, sys
mode = sys.argv[1]
if mode == "build":
    import synth.build, synth.cli, synth.show
    import runtime
    law = runtime.load("artifacts/ch2_hinf.h5")
    synth.show.case_line("case", {"L2": 1.0, "E_tau": 2.0, "t_r": 4.0})
else:
    import runtime
    from runtime.sim import run
    from synth.show import stored_cases
    art = runtime.read_artifact("artifacts/ch2_hinf.h5")
    plant, cases = stored_cases(art)
    import dataclasses
    scenario = dataclasses.replace(dict(cases)["with_disturbance"], duration=0.01, index_horizon=0.01)
    run(runtime.controller_from_artifact(art), plant, scenario)
print(json.dumps(sorted(m for m in sys.modules if m.startswith(("runtime", "synth", "numpy.random")))))
"""


def imported(mode):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", PROBE, mode], cwd=ROOT, env=env, check=True,
                          capture_output=True, text=True)
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


def test_a_chapter_2_build_and_load_import_neither_explicit_runs_nor_the_closed_chain():
    modules = imported("build")
    assert {"synth.build", "synth.show", "runtime.laws.lti", "runtime.robots.planar_arm"} <= modules
    for name in ("synth.explicit_runs", "runtime.explicit_sim", "runtime.laws.lpv",
                 "runtime.robots.closed_chain", "runtime.underactuated"):
        assert name not in modules, name


def test_a_noise_free_run_does_not_import_numpy_random():
    modules = imported("run")
    assert "runtime.sim" in modules and "numpy.random" not in modules
