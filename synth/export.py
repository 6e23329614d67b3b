"""Export an artifact's tree as JSON for controllers and tools that do not read HDF5.

Groups become ``{"attrs": {...}, "items": {...}}``, arrays nested lists (row-major), strings
stay strings.  JSON has no infinity or NaN, so a non-finite float is written as one of the
strings ``"inf"``, ``"-inf"`` and ``"nan"`` (never ``null``, which JSON readers also produce
for a missing value); :func:`from_plain_number` reads one back.

The simulation traces (the per-sample datasets directly in ``/simulation/<case>``: ``t``,
``q``, ``tau``, ...) are almost all of an artifact's size and are left out unless asked for;
the cases' attributes (the indexes), their ``scenario`` and ``events`` groups and the
simulated plant stay.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from runtime.artifact import Artifact, Group
from synth.artifact import atomic_path

def _number(value):
    """A JSON-ready scalar: finite floats and ints as they are, non-finite floats as strings."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _plain_array(arr: np.ndarray):
    if arr.dtype.kind != "f":
        return arr.tolist()
    if arr.ndim == 0:
        return _number(float(arr))
    return [_plain_array(row) for row in arr] if arr.ndim > 1 else [_number(v) for v in arr.tolist()]


def to_plain(node):
    """The artifact tree ``node`` as JSON-ready dicts, lists, numbers and strings.

    Groups become ``{"attrs": ..., "items": ...}`` (keys sorted); arrays nested lists
    (row-major); string tuples lists; non-finite floats the strings ``"inf"``, ``"-inf"``,
    ``"nan"``.
    """
    if isinstance(node, Group):
        return {"attrs": {k: to_plain(v) for k, v in sorted(node.attrs.items())},
                "items": {k: to_plain(v) for k, v in sorted(node.items.items())}}
    if isinstance(node, str):
        return node
    if isinstance(node, tuple):
        return list(node)
    return _plain_array(np.asarray(node))


def from_plain_number(value) -> float:
    """The float a JSON-exported number stands for: numbers as they are, ``"inf"``, ``"-inf"``
    and ``"nan"`` as the non-finite floats.  ValueError for any other string."""
    if isinstance(value, str):
        if value not in ("inf", "-inf", "nan"):
            raise ValueError(f"{value!r} is not an exported number")
        return float(value)
    return float(value)


def without_traces(root: Group) -> Group:
    """A copy of ``root`` whose ``/simulation/<case>`` groups keep their attributes and
    subgroups (``scenario``, ``events``) but not their per-sample datasets."""
    if not root.has("simulation"):
        return root
    simulation = root.get("simulation")
    cases = {name: Group(dict(case.attrs), {k: v for k, v in case.items.items()
                                            if isinstance(v, Group)})
             if isinstance(case, Group) and "t" in case.items else case
             for name, case in simulation.items.items()}
    items = dict(root.items)
    items["simulation"] = Group(dict(simulation.attrs), cases)
    return Group(dict(root.attrs), items)


def export_json(artifact: Artifact, out: Path, *, with_traces: bool = False) -> None:
    """Write the artifact tree as JSON to ``out``, atomically.

    Parameters
    ----------
    artifact : Artifact
    out : Path
    with_traces : bool, optional
        Keep the simulation traces (see the module docstring); off by default.
    """
    root = artifact.root if with_traces else without_traces(artifact.root)
    text = json.dumps(to_plain(root), indent=1, allow_nan=False)
    with atomic_path(Path(out)) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
