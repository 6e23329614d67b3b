"""The build pipeline: spec → problem → solution → certificate → simulation → artifact."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from runtime import controller_from_artifact, load
from runtime.artifact import Artifact, Group
from runtime.sim import run
from runtime.stored import result_to_items, robot_to_group, scenario_to_group
from synth.artifact import new_root, write_artifact
from runtime.errors import ArtifactError
from synth.errors import SpecError, SynthesisError
from synth.kinds import KINDS
from synth.spec import Spec, load_spec


@dataclass
class BuildReport:
    """What one build produced, for the CLI to print."""

    spec: str
    artifact: str
    kind: str
    result: str
    passed: bool
    failed_checks: list = field(default_factory=list)
    indexes: dict = field(default_factory=dict)


def kind_of(spec: Spec):
    """The registry row the spec's ``kind`` names."""
    kind = spec.root.raw("kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise spec.error(f"unknown kind {kind!r}", ("kind",), "one of: " + ", ".join(sorted(KINDS)))
    return KINDS[kind]


def artifact_path(spec: Spec, out_dir: Path) -> Path:
    name = spec.root.raw("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-." for c in name) \
            or name.startswith("."):
        raise spec.error(f"name {name!r} cannot name a file", ("name",),
                         "letters, digits, '_', '-', '.' (not starting with '.')")
    return out_dir / f"{name}.h5"


def build(spec_path: str | Path, out_dir: str | Path, sign_key: bytes | None = None) -> BuildReport:
    """Build one spec into ``out_dir/<name>.h5`` (signed with ``sign_key`` if given) and load
    it back with the runtime; raises SpecError, SynthesisError or ArtifactError (the runtime
    refuses the artifact, which is then removed)."""
    spec = load_spec(spec_path)
    kind = kind_of(spec)
    path = artifact_path(spec, Path(out_dir))
    problem = kind.read_problem(spec)
    solution = kind.solve(problem)
    cert = kind.certify(problem, solution)
    root = new_root(kind.name, spec.root.raw("name"), spec.sha256, cert.passed)
    root.items["spec"] = spec.text
    kind.store(problem, solution, root)
    kind.layout.check(root)             # a writer that drifts from its declaration fails here
    root.items["certificate"] = cert.to_group()
    indexes = {}
    plan = getattr(problem, "simulation", None)
    if plan is not None and cert.passed:
        extra = None if kind.indexes is None else partial(kind.indexes, problem, solution)
        indexes = simulate_into(root, plan, str(path), extra)
    write_artifact(path, root, sign_key)
    try:
        load(path, allow_unverified=not cert.passed, key=sign_key)
    except ArtifactError as exc:
        path.unlink()
        raise ArtifactError(f"{spec_path}: the runtime refuses the artifact built from it: {exc}") from None
    return BuildReport(str(spec_path), str(path), kind.name, kind.describe(problem, solution, cert),
                       cert.passed, cert.failed_checks, indexes)


def simulate_into(root: Group, plan, path: str, extra_indexes=None) -> dict:
    """Run every case of ``plan`` with the controller the runtime reads from ``root``.

    ``extra_indexes(plant, result) -> dict``, if given (the kind's ``indexes`` hook bound to
    its problem and solution), adds indexes to the standard ones of each case.  A run that
    diverges is a SynthesisError naming the case: the design does not hold on that scenario.
    """
    controller = controller_from_artifact(Artifact(path, root))
    group = root.group("simulation")
    group.items["plant"] = robot_to_group(plan.plant)
    indexes = {}
    for name, scenario in plan.cases:
        try:
            result = run(controller, plan.plant, scenario)
        except FloatingPointError as exc:
            raise SynthesisError(f"simulation case '{name}' diverged: {exc}") from None
        case_indexes = dict(result.indexes)
        if extra_indexes is not None:
            case_indexes.update(extra_indexes(plan.plant, result))
        case = Group(dict(case_indexes), {**result_to_items(result), "scenario": scenario_to_group(scenario)})
        group.items[name] = case
        indexes[name] = case_indexes
    return indexes


def specs_in(target: str | Path) -> list[Path]:
    """A spec file, or every ``*.yaml`` in a folder (sorted)."""
    target = Path(target)
    if target.is_dir():
        found = sorted(target.glob("*.yaml"))
        if not found:
            raise SpecError(f"no *.yaml specs in folder {target}")
        return found
    return [target]
