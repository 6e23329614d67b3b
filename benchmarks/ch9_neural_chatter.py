"""The chatter of the squeeze forces h_os of the Sect. 9.8 neural designs
(specs/ch9_neural_arc_*.yaml), measured on the plant's squeeze recomputed from the run
(``load_series``): its amplitude, frequency and dependence on the control period, and the
variants that isolate its cause (no k(x_e) sgn(s) term, other ρ, other periods) and the
boundary layer sat(s/φ) in place of sgn(s).

Per run, on arm A's block Γ_s = [f_x, f_y, η] over t in [T0, duration]:
``hf_rms`` / ``hf_peak`` (N) the RMS and the largest |·| of the fast part of [f_x, f_y] (the
squeeze minus its centred moving average over ``WINDOW`` s), ``freq`` (Hz) the frequency of the
largest FFT line of that fast part, ``alt`` the fraction of consecutive control periods in
which the period-to-period change of f_x flips sign (1 = a pure alternation at the Nyquist
frequency 1/(2 dt), 0.5 for noise, 0 for a smooth signal), and E_hos, L2, E_tau.

Run: PYTHONPATH=. python benchmarks/ch9_neural_chatter.py [label prefix ...]   (about three
minutes for every variant)
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import yaml

from runtime.sim import run
from synth.kinds import KINDS
from synth.problems.cooperative_hybrid import load_series
from synth.spec import parse_spec

ROOT = Path(__file__).resolve().parents[1]
#: Start of the measured window (s, after the initial transient) and the moving-average window (s).
T0, WINDOW = 0.1, 0.04
#: Widths φ (m/s, rad/s) of the boundary layer sat(s/φ) tried in place of sgn(s).
LAYERS = (1e-4, 1e-3, 1e-2)


def simulate(data: dict):
    """(indexes, load series, control period) of one neural spec variant."""
    kind = KINDS[data["kind"]]
    problem = kind.read_problem(parse_spec(yaml.safe_dump(data), "variant.yaml"))
    plant = problem.simulation.plant
    (_, scenario), = problem.simulation.cases
    result = run(problem.law(), plant, scenario)
    indexes = kind.indexes(problem, kind.solve(problem), plant, result)
    series = load_series(plant, problem.setup.path(), result.t, result.q, result.qd, result.tau)
    return indexes, series, problem.setup.dt


def chatter(series, dt: float) -> dict:
    """The measures of the module docstring."""
    t, squeeze = series.t, series.squeeze[:, :2]
    keep = t >= T0
    step = float(t[1] - t[0])
    width = max(1, int(round(WINDOW / step)))
    kernel = np.ones(width) / width
    smooth = np.column_stack([np.convolve(squeeze[:, j], kernel, mode="same") for j in range(2)])
    fast = (squeeze - smooth)[keep][width:-width]
    spectrum = np.abs(np.fft.rfft(fast[:, 0] - fast[:, 0].mean()))
    freqs = np.fft.rfftfreq(len(fast), step)
    per = int(round(dt / step))
    sampled = squeeze[keep][::per, 0]                 # f_x at the control instants
    change = np.diff(sampled)
    flips = np.sign(change[1:]) * np.sign(change[:-1]) < 0
    return {"hf_rms": float(np.sqrt(np.mean(np.sum(fast**2, axis=1)))),
            "hf_peak": float(np.abs(fast).max()),
            "freq": float(freqs[1:][np.argmax(spectrum[1:])]),
            "alt": float(flips.mean())}


def variants(base: dict):
    """(label, spec data) of the base spec and its one-change variants."""
    def changed(*edits):
        data = copy.deepcopy(base)
        for path, value in edits:
            node = data
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
        return data
    yield "as specified (dt 4 ms)", base
    yield "k(x_e) = 0 (vsc_gain 0)", changed((("network", "vsc_gain"), 0.0))
    yield "rho = 0.01", changed((("network", "rho"), 0.01))
    yield "rho = 0.9", changed((("network", "rho"), 0.9))
    yield "dt 8 ms", changed((("control", "dt"), 0.008))
    yield "dt 2 ms", changed((("control", "dt"), 0.002))
    yield "dt 1 ms (sim 1 ms)", changed((("control", "dt"), 0.001), (("simulation", "dt"), 0.001))
    yield "dt 1 ms, k(x_e) = 0", changed((("control", "dt"), 0.001), (("simulation", "dt"), 0.001),
                                         (("network", "vsc_gain"), 0.0))
    for width in LAYERS:
        yield f"boundary layer {width:g}", changed((("network", "boundary_layer"), width))


def main() -> None:
    only = sys.argv[1:]          # optional label prefixes: run only those variants
    for name in ("ch9_neural_arc_full", "ch9_neural_arc_passive"):
        base = yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
        for label, data in variants(base):
            if only and not any(label.startswith(o) for o in only):
                continue
            indexes, series, dt = simulate(data)
            c = chatter(series, dt)
            print(f"{name:23s} {label:24s} hf_rms {c['hf_rms']:.4f} N  hf_peak {c['hf_peak']:.4f} N  "
                  f"freq {c['freq']:6.1f} Hz  alt {c['alt']:.2f}  E_hos {indexes['E_hos']:.4f}  "
                  f"L2 {indexes['L2']:.5f}  E_tau {indexes['E_tau']:.4f}", flush=True)


if __name__ == "__main__":
    main()
