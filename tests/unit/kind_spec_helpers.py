"""Helpers shared by the kind tests: spec variants, building them, forging artifacts."""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

from runtime.artifact import read_artifact
from synth.artifact import write_artifact
from synth.build import build
from synth.errors import SpecError, SynthesisError
from synth.kinds import KINDS
from synth.spec import Spec, parse_spec

#: Values each number of a valid spec is set to, one at a time, by :func:`extremes_survive`.
EXTREMES = (0, -1, 1e-320, 1e300, 1.7e308, 10**400, "min", [1, 2], True)


class _Dumper(yaml.SafeDumper):
    def ignore_aliases(self, data):          # specs refuse anchors; write repeated lists out
        return True


def dump(data: dict) -> str:
    return yaml.dump(data, Dumper=_Dumper)


def with_changes(base: dict, *changes) -> dict:
    """A deep copy of ``base`` with (path, value) changes; value ``None`` deletes the key."""
    data = copy.deepcopy(base)
    for path, value in changes:
        node = data
        for key in path[:-1]:
            node = node.setdefault(key, {})
        if value is None:
            node.pop(path[-1], None)
        else:
            node[path[-1]] = copy.deepcopy(value)
    return data


def read(data: dict):
    """The kind's problem read from ``data`` as spec text."""
    return KINDS[data["kind"]].read_problem(parse_spec(dump(data), "test.yaml"))


def built(data: dict, tmp_path: Path) -> Path:
    """Build ``data`` as a spec under ``tmp_path``; the artifact's path."""
    spec = tmp_path / f"{data['name']}.yaml"
    spec.write_text(dump(data))
    return Path(build(spec, tmp_path / "out").artifact)


def round_trip(data: dict, tmp_path: Path):
    """``data`` read and solved in memory, and built and loaded back from its artifact:
    (kind, problem, solution, artifact path, loaded problem, loaded solution)."""
    kind = KINDS[data["kind"]]
    problem = read(data)
    solution = kind.solve(problem)
    path = built(data, tmp_path)
    loaded_problem, loaded = kind.load(read_artifact(path))
    return kind, problem, solution, path, loaded_problem, loaded


def rewritten(path: Path, tmp_path: Path, edit) -> Path:
    """The artifact with ``edit(root)`` applied and its hash recomputed (a forged file)."""
    root = read_artifact(path).root
    edit(root)
    out = tmp_path / f"forged_{path.name}"
    write_artifact(out, root)
    return out


def set_item(path: str, value):
    """An ``edit`` for :func:`rewritten` replacing the dataset at ``path``."""
    def edit(root):
        group, name = path.rsplit("/", 1)
        root.get(group).items[name] = value
    return edit


def set_attr(path: str, name: str, value):
    """An ``edit`` for :func:`rewritten` replacing attribute ``name`` of the group at ``path``."""
    def edit(root):
        root.get(path).attrs[name] = value
    return edit


def _leaf_paths(tree, path=()):
    if isinstance(tree, dict):
        items = tree.items()
    elif isinstance(tree, list):
        items = enumerate(tree)
    else:
        yield path
        return
    for key, value in items:
        yield from _leaf_paths(value, path + (key,))


def extremes_survive(spec_path: Path) -> list[str]:
    """Every leaf of a spec (but kind and name) set to each of :data:`EXTREMES`: read, solve and
    certify may only raise SpecError (with a line) or SynthesisError.  Returns the escapes."""
    text = spec_path.read_text()
    parsed = parse_spec(text, str(spec_path))
    kind = KINDS[parsed.data["kind"]]
    escapes = []
    for path in _leaf_paths(parsed.data):
        if path[0] in ("kind", "name", "description"):
            continue
        for value in EXTREMES:
            data = copy.deepcopy(parsed.data)
            node = data
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
            try:
                problem = kind.read_problem(Spec(str(spec_path), text, data, parsed.lines))
                solution = kind.solve(problem)
                kind.certify(problem, solution)
            except SpecError as exc:
                if exc.line is None:
                    escapes.append(f"{'.'.join(map(str, path))} = {value!r}: SpecError without a line")
            except SynthesisError:
                pass
            except Exception as exc:                   # noqa: BLE001 - the test reports it
                escapes.append(f"{'.'.join(map(str, path))} = {value!r}: {type(exc).__name__}: {exc}")
    return escapes
