"""Export an artifact's gains as a MATLAB ``.mat`` file (``scipy.io.savemat``).

Every dataset and attribute of ``/problem`` and ``/solution`` becomes one variable, named by
:func:`mat_name` from its path: ``/solution/K/A`` is ``K_A``, ``/solution/Kd attr dt`` is
``Kd_dt``, ``/solution attr gamma`` is ``gamma``, ``/problem/robot/masses`` is
``robot_masses``; the computed-torque group gives its names unprefixed (``Kp``, ``Kd``,
``output_scale``) and the LPV grid ``/problem/rho`` is ``rho_grid``.  ``artifact_kind``,
``artifact_name`` and ``artifact_content_sha256`` say where the numbers come from.  Matrices
keep their shape (MATLAB sees the same n×m matrix), vectors are columns, a list of strings is
a cell array; the simulation logs are not exported.  ``docs/export.md`` tabulates the names
of every kind (:func:`names_table`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.io

from runtime.artifact import Artifact, Group
from runtime.layouts import LAYOUTS
from synth.artifact import atomic_path

#: Groups whose entries are named without the group's prefix.
UNPREFIXED = ("problem", "solution", "problem/computed_torque")
#: Names changed after the rule, because the rule's name would mislead.
RENAMED = {"rho": "rho_grid"}
#: The root attributes exported, under ``artifact_<attr>``.
PROVENANCE = ("kind", "name", "content_sha256")


def mat_name(path: str, attr: str | None = None) -> str:
    """The MATLAB variable name of the dataset ``path`` or of attribute ``attr`` of it.

    >>> mat_name("solution/Kd/A"), mat_name("solution/Kd", "dt"), mat_name("solution", "gamma")
    ('Kd_A', 'Kd_dt', 'gamma')
    """
    group, _, leaf = path.rpartition("/")
    if attr is not None:
        group, leaf = path, attr
    prefix = "" if group in UNPREFIXED else group.split("/", 1)[1].replace("/", "_") + "_"
    name = prefix + leaf
    return RENAMED.get(name, name)


def _mat_value(value):
    if isinstance(value, tuple):
        cells = np.empty(len(value), dtype=object)
        cells[:] = value
        return cells
    return value


def _variables(group: Group, path: str, out: dict) -> None:
    for attr, value in group.attrs.items():
        out.setdefault(mat_name(path, attr), []).append(_mat_value(value))
    for key, value in group.items.items():
        child = f"{path}/{key}"
        if isinstance(value, Group):
            _variables(value, child, out)
        else:
            out.setdefault(mat_name(child), []).append(_mat_value(value))


def mat_variables(artifact: Artifact) -> dict:
    """The variables :func:`export_mat` writes, name → value (numpy array, str or cells).

    Raises
    ------
    ValueError
        If two entries would get the same name (a layout the naming rule does not cover).
    """
    found: dict[str, list] = {}
    for top in ("problem", "solution"):
        _variables(artifact.root.get(top), top, found)
    clashes = sorted(name for name, values in found.items() if len(values) > 1)
    if clashes:
        raise ValueError(f"MAT names {clashes} stand for more than one artifact entry")
    variables = {name: values[0] for name, values in found.items()}
    variables.update({f"artifact_{a}": str(artifact.attrs[a]) for a in PROVENANCE})
    return variables


def export_mat(artifact: Artifact, out: Path) -> None:
    """Write :func:`mat_variables` to the MATLAB file ``out`` (format 5), atomically."""
    variables = mat_variables(artifact)
    with atomic_path(Path(out)) as tmp:
        with open(tmp, "wb") as handle:
            scipy.io.savemat(handle, variables, oned_as="column", do_compression=True)


def names_table(kind: str) -> str:
    """The Markdown table of ``kind``'s MAT variables, from its layout (``docs/export.md``)."""
    rows = ["| variable | from | meaning |", "|---|---|---|"]
    for entry in LAYOUTS[kind].entries():
        rows.append(f"| `{mat_name(entry.path, entry.attr)}` | `{entry.where}` | {entry.meaning} |")
    return "\n".join(rows)


if __name__ == "__main__":
    for kind in (sys.argv[1:] or LAYOUTS):
        print(f"### `{kind}`\n\n{names_table(kind)}\n")
