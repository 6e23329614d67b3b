"""The runtime is numpy + h5py + the standard library (DESIGN.md, "Layers and data flow").

A fresh interpreter imports ``runtime`` and then every runtime module found on disk, one
after the other, and records which top-level packages each import added to
``sys.modules``; none of them may be a design-time dependency or ``synth`` itself.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import runtime

FORBIDDEN = {"scipy", "cvxpy", "control", "yaml", "matplotlib", "sympy", "synth", "slycot",
             "clarabel"}

# The modules the design names; any further module found in the package is checked too.
REQUIRED = {"runtime", "runtime.artifact", "runtime.errors", "runtime.expr", "runtime.robots",
            "runtime.robots.planar_arm", "runtime.robots.actuation",
            "runtime.robots.linearization", "runtime.sim", "runtime.stored", "runtime.indexes",
            "runtime.laws", "runtime.laws.lti"}

PROBE = """
import importlib, json, sys
def tops():
    return {m.split('.')[0] for m in sys.modules}
before = tops()
added = {}
for name in sys.argv[1:]:
    importlib.import_module(name)
    now = tops()
    added[name] = sorted(now - before)
    before = now
added['<all>'] = sorted(tops())
print(json.dumps(added))
"""


def runtime_modules() -> list[str]:
    """Every module of the runtime package, found on disk without importing it."""
    names = {"runtime"}

    def walk(path: Path, prefix: str) -> None:
        for info in pkgutil.iter_modules([str(path)]):
            name = f"{prefix}.{info.name}"
            names.add(name)
            if info.ispkg:
                walk(path / info.name, name)

    walk(Path(runtime.__file__).parent, "runtime")
    return ["runtime"] + sorted(names - {"runtime"})


@pytest.fixture(scope="module")
def added_by_module() -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE, *runtime_modules()], capture_output=True,
                          text=True, timeout=120, cwd=Path(runtime.__file__).parents[1])
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_required_modules_exist():
    found = set(runtime_modules())
    assert REQUIRED <= found, sorted(REQUIRED - found)


def test_every_module_was_imported(added_by_module):
    assert set(runtime_modules()) <= set(added_by_module)
    loaded = set(added_by_module["<all>"])
    assert {"runtime", "numpy", "h5py"} <= loaded


@pytest.mark.parametrize("module", runtime_modules())
def test_module_imports_nothing_heavy(module, added_by_module):
    heavy = set(added_by_module[module]) & FORBIDDEN
    assert not heavy, f"importing {module} pulls in {sorted(heavy)}"


def test_nothing_heavy_after_importing_everything(added_by_module):
    assert not set(added_by_module["<all>"]) & FORBIDDEN
