"""Comparison of a rebuilt artifact with its golden copy: the list of figures that moved.

What a user relies on is compared, raw matrices are not (state-space realizations and LMI
solutions are not unique): the verdict and every check (exactly), every scalar figure of
``/certificate`` and ``/solution``, the controller's frequency response where the solution
is an LTI controller, and the scalar indexes of every simulated case the golden holds.  A
case may carry more datasets or attributes than its golden (logs added later): only the
indexes present in the golden are compared, and a missing one is reported.

Tolerances are relative, |new − golden| ≤ rtol · max(|new|, |golden|), per kind and group
of figures with per-figure overrides, except for the figures listed in ``absolute``, which sit at rounding level (residuals of exactly solved
equations) and are compared as |new − golden| ≤ atol.  The values and the measurements they
rest on are in tests/golden/test_golden.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from runtime.artifact import Artifact, Group
from synth.lti import StateSpace

FREQUENCIES = np.logspace(-3, 5, 17)      # rad/s, where controller responses are compared


@dataclass(frozen=True)
class Tolerance:
    """Relative tolerances of one kind's figures.

    ``relative`` overrides ``figures`` for the attributes it names; ``absolute`` maps the
    attributes compared absolutely to their atol.
    """

    figures: float                  # /certificate and /solution scalar attributes
    indexes: float                  # /simulation/<case> attributes (L2, E_tau, J1, J2, t_r)
    response: float = 0.0           # ‖K_new(jω) − K(jω)‖ / ‖K(jω)‖ at every ω of FREQUENCIES
    relative: dict = field(default_factory=dict)
    absolute: dict = field(default_factory=dict)


def compare_artifacts(new: Artifact, golden: Artifact, tolerance: Tolerance) -> list[str]:
    """Every difference of ``new`` from ``golden`` beyond ``tolerance``, one line each."""
    if new.kind != golden.kind:
        return [f"kind {new.kind} vs golden {golden.kind}"]
    out = [] if new.verified == golden.verified else [f"verified {new.verified} vs golden {golden.verified}"]
    for path in ("certificate", "solution"):
        got, want = _scalars(new.root, path), _scalars(golden.root, path)
        out += [f"{path}.{key}: not in golden" for key in sorted(set(got) - set(want))]
        out += _compare_scalars(path, got, want, tolerance.figures, tolerance.relative, tolerance.absolute)
    if golden.root.has("solution/K/A"):             # an LTI controller (game kinds' K is a matrix)
        out += _compare_response(new, golden, tolerance.response)
    if golden.root.has("simulation"):
        for name, case in sorted(golden.root.get("simulation").items.items()):
            if isinstance(case, Group) and "L2" in case.attrs:
                path = f"simulation/{name}"
                if not new.root.has(path):
                    out.append(f"{path}: missing")
                    continue
                out += _compare_scalars(path, _scalars(new.root, path), _scalars(golden.root, path),
                                        tolerance.indexes, {}, tolerance.absolute)
    return out


def _scalars(root: Group, path: str) -> dict:
    group = root.get(path) if root.has(path) else Group()
    return {k: v for k, v in group.attrs.items() if np.ndim(v) == 0 and not isinstance(v, str)}


def _compare_scalars(path: str, got: dict, want: dict, default: float, relative: dict,
                     absolute: dict) -> list[str]:
    out = []
    for key, value in sorted(want.items()):
        where, rtol = f"{path}.{key}", relative.get(key, default)
        if key not in got:
            out.append(f"{where}: missing")
        elif np.asarray(value).dtype.kind == "b":
            if bool(got[key]) != bool(value):
                out.append(f"{where}: {bool(got[key])} vs golden {bool(value)}")
        elif not _close(float(got[key]), float(value), rtol, absolute.get(key)):
            bound = f"atol {absolute[key]:g}" if key in absolute else f"rtol {rtol:g}"
            out.append(f"{where}: {float(got[key]):.10g} vs golden {float(value):.10g} ({bound})")
    return out


def _close(a: float, b: float, rtol: float, atol: float | None) -> bool:
    if not (math.isfinite(a) and math.isfinite(b)):
        return a == b or (math.isnan(a) and math.isnan(b))
    if atol is not None:
        return abs(a - b) <= atol
    return abs(a - b) <= rtol * max(abs(a), abs(b))


def _compare_response(new: Artifact, golden: Artifact, rtol: float) -> list[str]:
    k_new, k_old = (StateSpace(*(a.array(f"solution/K/{m}") for m in "ABCD")) for a in (new, golden))
    out = []
    for w in FREQUENCIES:
        want = k_old.evaluate(1j * w)
        error = np.linalg.norm(k_new.evaluate(1j * w) - want, 2) / np.linalg.norm(want, 2)
        if not error <= rtol:
            out.append(f"solution.K(j{w:.3g}): relative error {error:.3g} (rtol {rtol:g})")
    return out
