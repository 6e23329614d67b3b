"""Human-readable summaries of artifacts, and re-running their stored simulation cases."""

from __future__ import annotations

import numpy as np

import runtime
from runtime.artifact import Artifact, Group
from runtime.errors import ArtifactError
from runtime.indexes import INDEXES
from runtime.sim import run
from runtime.stored import robot_from_group, scenario_from_group

#: Certificate arrays that are a point ρ (suffix "") or a rate ρ̇ (suffix "/s") of the scheduling
#: parameters, shown per parameter in the unit the spec gave them in.
SCHEDULING_POINTS = {"worst_point": "", "frozen_bound_point": "", "worst_rate": "/s"}

#: Certificate arrays up to this many entries (points in ρ, not spectra) are shown in full.
SHOWN_ARRAY_SIZE = 8


def describe(artifact: Artifact) -> str:
    """The summary ``synth show`` prints; every string from the artifact goes through
    :func:`printable`, every value through :func:`_fmt`, so no stored value can reach the
    terminal as control characters or fail to print."""
    from synth.explicit_runs import INDEX_KEYS, index_line

    a = artifact.attrs
    lines = [printable(artifact.path),
             f"  kind {printable(a['kind'])}, name {printable(a['name'])}, synth "
             f"{printable(a['synth_version'])}, format {printable(a['format'])} v{int(a['format_version'])}",
             f"  verified: {bool(a['verified'])}"]
    solution = _group(artifact, "solution")
    lines += [f"  {printable(k)} = {_fmt(v)}" for k, v in sorted(solution.attrs.items())
              if _is_number(v)]
    status = solution.items.get("solver_status", ())
    if status and isinstance(status, tuple):
        lines.append(f"  solver: {'; '.join(printable(s) for s in status)}")
    certificate = _group(artifact, "certificate")
    lines.append("  certificate:")
    lines += [f"    {printable(k):<28} {_fmt(v)}" for k, v in sorted(certificate.attrs.items())]
    arrays = certificate.items
    rho = scheduling_units(artifact)
    lines += [f"    {printable(k):<28} {printable(_fmt_array(k, v, rho))}"
              for k, v in sorted(arrays.items())
              if isinstance(v, np.ndarray) and v.ndim == 1 and v.size <= SHOWN_ARRAY_SIZE]
    notes = arrays.get("notes", ())
    lines += [f"  note: {printable(note)}" for note in (notes if isinstance(notes, tuple) else ())]
    simulation = artifact.root.items.get("simulation")
    for name, case in sorted(simulation.items.items() if isinstance(simulation, Group) else ()):
        if isinstance(case, Group) and all(_is_number(case.attrs.get(k)) for k in ("L2", "E_tau")):
            extra = "".join(f"   {printable(k)} = {_fmt(v, '.4g')}" for k, v in sorted(case.attrs.items())
                            if k not in ("L2", "E_tau", "t_r"))
            lines.append(f"  simulation {printable(name):<22} L2[x~] = {float(case.attrs['L2']):.4f}   "
                         f"E[tau] = {float(case.attrs['E_tau']):.4f} N m s{extra}")
        elif isinstance(case, Group) and any(_is_number(case.attrs.get(k)) for k in INDEX_KEYS):
            lines.append(f"  simulation {index_line(printable(name), case.attrs)}")
    return "\n".join(lines)


def printable(text: str) -> str:
    """``text`` with every non-printable character (ANSI escapes, newlines, bidi controls)
    replaced by its escaped form, e.g. ``\\x1b``."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


def _group(artifact: Artifact, path: str) -> Group:
    node = artifact.root.get(path)
    if not isinstance(node, Group):
        raise ArtifactError(f"{artifact.path}: '/{path}' is a dataset, expected a group")
    return node


def _is_number(value) -> bool:
    return isinstance(value, (np.ndarray, np.generic)) and value.ndim == 0 and value.dtype.kind in "fi"


def stored_cases(artifact: Artifact):
    """The true plant and the (name, Scenario) cases stored under /simulation."""
    if not artifact.root.has("simulation/plant"):
        raise ArtifactError(f"{artifact.path}: has no stored simulation (its spec had no 'simulation' section)")
    group = artifact.root.get("simulation")
    plant = robot_from_group(group.get("plant"))
    cases = [(name, scenario_from_group(case.get("scenario"))) for name, case in sorted(group.items.items())
             if isinstance(case, Group) and case.has("scenario")]
    return plant, cases


#: The index names of a robot run (``runtime.sim.run``'s ``Result.indexes``).
_ROBOT_INDEXES = frozenset(INDEXES) | {"t_r"}


def case_line(case: str, idx: dict) -> str:
    """A simulated case's indexes on one line: those of an explicit plant
    (``synth.explicit_runs.index_line``), else L2[x~] and E[tau] first where the run has them
    (a closed chain's runtime run has E[tau] only: its load-space indexes are the kind's, in
    the certificate), then the others by name.  (``synth.explicit_runs``, and the explicit
    simulation and laws it imports, is imported only for indexes a robot run does not give.)"""
    if not idx.keys() <= _ROBOT_INDEXES:
        from synth.explicit_runs import INDEX_KEYS, index_line

        if any(k in idx for k in INDEX_KEYS):
            return index_line(case, idx)
    parts = [f"L2[x~] = {idx['L2']:.4f}"] if "L2" in idx else []
    parts += [f"E[tau] = {idx['E_tau']:.4f} N m s"] if "E_tau" in idx else []
    parts += [f"{k} = {v:.4g}" for k, v in sorted(idx.items()) if k not in ("L2", "E_tau", "t_r")]
    return f"{case:<22} " + "   ".join(parts)


def simulate_artifact(path: str, plot_file: str | None = None) -> int:
    """Load the controller with the runtime and re-run every stored case; print the indexes."""
    artifact = runtime.read_artifact(path)
    controller = runtime.controller_from_artifact(artifact)
    plant, cases = stored_cases(artifact)
    results = {}
    for name, scenario in cases:
        results[name] = run(controller, plant, scenario)
        idx = results[name].indexes
        print(case_line(name, idx) + (f"   (t_r = {idx['t_r']:g} s)" if "t_r" in idx else ""))
    if plot_file:
        from synth.plot import plot_runs
        plot_runs(results, plot_file, title=str(artifact.attrs["name"]))
        print(f"wrote {plot_file}")
    return 0


def scheduling_units(artifact: Artifact) -> list[tuple[str, str]] | None:
    """(name, unit) of each scheduling parameter, the unit as the stored ``/spec`` gave it
    (docs/specs.md: default ``deg`` in the robot form, ``none`` in the explicit form); None
    when the spec has no scheduling list."""
    import yaml

    try:
        spec = yaml.safe_load(str(artifact.root.items.get("spec", "")))
    except yaml.YAMLError:
        return None
    entries = spec.get("scheduling") if isinstance(spec, dict) else None
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        return None
    default = "deg" if "robot" in spec else "none"
    return [(str(e.get("name", f"rho{i + 1}")), str(e.get("unit", default))) for i, e in enumerate(entries)]


def _fmt_array(key: str, v, rho) -> str:
    """A short certificate array; a point or rate of ρ per parameter in the spec's units (the
    artifact holds radians)."""
    v = np.asarray(v)
    if key not in SCHEDULING_POINTS or rho is None or len(rho) != v.size or v.dtype.kind != "f":
        return np.array2string(v, precision=6)
    rate = SCHEDULING_POINTS[key] == "/s"
    parts = []
    for (name, unit), x in zip(rho, v):
        shown = np.rad2deg(x) if unit == "deg" else x
        label = ("" if unit == "none" else f" {unit}") + ("/s" if rate else "")
        parts.append(f"{name}{chr(39) if rate else ''} = {shown:.6g}{label}")
    return ", ".join(parts)


def _fmt(v, spec: str = ".6g") -> str:
    """A stored value as the summary shows it: strings made printable, bools as pass/FAIL,
    numbers by ``spec``, arrays abridged."""
    if isinstance(v, str):
        return printable(v)
    if isinstance(v, tuple):
        return printable(", ".join(v))
    if v.ndim:
        return np.array2string(v, precision=6, threshold=SHOWN_ARRAY_SIZE)
    if v.dtype.kind == "b":
        return "pass" if bool(v) else "FAIL"
    return format(float(v), spec)
