"""The build pipeline: spec → problem → solution → certificate → simulation → artifact."""

from __future__ import annotations

import dataclasses
import os
import threading
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from runtime import controller_from_artifact, load
from runtime.artifact import Artifact, Group
from runtime.errors import ArtifactError, ExpressionError
from runtime.sim import run
from runtime.sim_collector import collector_paused
from runtime.stored import result_to_items, robot_to_group, scenario_to_group
from synth.artifact import new_root, write_artifact
from synth.errors import SpecError, SynthesisError
from synth.kinds import KINDS
from synth.scenario_spec import SimulationPlan
from synth.spec import Section, Spec, load_spec


#: What a numerical breakdown deep in a solver, a verifier or a simulation raises: numpy's and
#: scipy's errors on singular, overflowing or non-finite arrays ("must not contain infs or NaNs").
NUMERICAL_ERRORS = (np.linalg.LinAlgError, FloatingPointError, OverflowError, ZeroDivisionError, ValueError)
#: The toolbox's own errors, which are ValueErrors too and pass through the stage boundaries.
OWN_ERRORS = (SpecError, ArtifactError, ExpressionError)
#: Longest artifact name: with the temporary file's prefix and suffix it stays under the
#: 255-byte file-name limit of common file systems.
MAX_NAME_LENGTH = 100


@dataclass
class BuildReport:
    """What one build produced, for the CLI to print; ``diverged`` maps each simulation case
    whose run broke down to the reason."""

    spec: str
    artifact: str
    kind: str
    result: str
    passed: bool
    failed_checks: list = field(default_factory=list)
    indexes: dict = field(default_factory=dict)
    diverged: dict = field(default_factory=dict)


@dataclass
class Simulated:
    """The indexes of each case that ran, and the reason of each case that diverged."""

    indexes: dict
    diverged: dict


def kind_of(spec: Spec):
    """The registry row the spec's ``kind`` names."""
    kind = spec.root.raw("kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise spec.error(f"unknown kind {kind!r}", ("kind",), "one of: " + ", ".join(sorted(KINDS)))
    return KINDS[kind]


def artifact_path(spec: Spec, out_dir: Path) -> Path:
    name = spec.root.raw("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-." for c in name) \
            or name.startswith(".") or len(name) > MAX_NAME_LENGTH:
        raise spec.error(f"name {_shortened(name)} cannot name a file", ("name",),
                         f"at most {MAX_NAME_LENGTH} letters, digits, '_', '-', '.' (not starting with '.')")
    return out_dir / f"{name}.h5"


def _shortened(name) -> str:
    text = repr(name)
    return text if len(text) <= 60 else f"{text[:40]}... ({len(name)} characters)"


def check_out_dir(out_dir: Path) -> None:
    """Refuse an output folder that is a file, or that cannot be created or written to."""
    existing = out_dir
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise SpecError(f"cannot write artifacts under {existing}: not a folder", file=str(out_dir),
                        expected="an output folder (--out)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise SpecError(f"cannot write artifacts in {existing}: permission denied", file=str(out_dir),
                        expected="a writable output folder (--out)")


def read_problem(kind, spec: Spec):
    """The kind's problem read from ``spec``; numbers too extreme to build it are a SpecError.

    The ``simulation`` section of an explicit plant (``plant:``, no robot) is read here, by
    :func:`synth.explicit_scenario_spec.explicit_plan` on the problem the kind read without it,
    and becomes the problem's ``simulation``: a case that cannot run is refused before solving.
    """
    body, section = _explicit_simulation(spec)
    try:
        problem = kind.read_problem(body)
        if section is not None:
            from synth.explicit_scenario_spec import explicit_plan
            problem = dataclasses.replace(problem, simulation=explicit_plan(section, problem))
        return problem
    except OWN_ERRORS:
        raise
    except NUMERICAL_ERRORS as exc:
        raise spec.error(f"the numbers are too extreme or badly scaled to set up the problem "
                         f"({describe_error(exc)})", (), "numbers of moderate magnitude") from None


def _explicit_simulation(spec: Spec) -> tuple[Spec, Section | None]:
    """(the spec without its ``simulation`` section, that section) for an explicit-plant spec
    that has one; (spec, None) otherwise."""
    data = spec.data
    if not (isinstance(data, dict) and "plant" in data and "robot" not in data
            and data.get("simulation") is not None):
        return spec, None
    body = dataclasses.replace(spec, data={k: v for k, v in data.items() if k != "simulation"})
    return body, Section(spec, ("simulation",), data["simulation"])


def staged(stage: str, function, *args):
    """``function(*args)``, a numerical breakdown in it turned into a SynthesisError naming the
    pipeline ``stage`` (solve, certify, simulate).

    numpy's overflow and invalid-value warnings are silenced inside: an iteration tried at an
    infeasible γ may overflow on its way to being rejected, and every result is checked for
    finiteness a posteriori (certificate, simulation), so the warnings would only print noise
    before the verdict or the one-line error.
    """
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return function(*args)
    except OWN_ERRORS:
        raise
    except NUMERICAL_ERRORS as exc:
        raise SynthesisError(f"{stage} broke down: the numbers are too extreme or badly scaled "
                             f"({describe_error(exc)}); rescale the plant, gains or weights") from None


def describe_error(exc: Exception) -> str:
    """``TypeName: message`` (shortened) of a breakdown, for reports."""
    return f"{type(exc).__name__}: {str(exc)[:200]}" if str(exc) else type(exc).__name__


def build(spec_path: str | Path, out_dir: str | Path, sign_key: bytes | None = None) -> BuildReport:
    """Build one spec into ``out_dir/<name>.h5`` (signed with ``sign_key`` if given) and load
    it back with the runtime; raises SpecError, SynthesisError or ArtifactError (the runtime
    refuses the artifact, which is then removed).

    A certified design whose simulation diverges is written flagged unverified, with a failed
    check ``simulation_<case>_finite`` in its certificate, so that it can be inspected.
    """
    spec = load_spec(spec_path)
    kind = kind_of(spec)
    path = artifact_path(spec, Path(out_dir))
    check_out_dir(Path(out_dir))
    with collector_paused():            # the kind's modules (and scipy) import here
        problem = read_problem(kind, spec)
    solution = staged("solve", kind.solve, problem)
    cert = staged("certify", kind.certify, problem, solution)
    root = new_root(kind.name, spec.root.raw("name"), spec.sha256, cert.passed)
    root.items["spec"] = spec.text
    kind.store(problem, solution, root)
    kind.layout.check(root)             # a writer that drifts from its declaration fails here
    root.items["certificate"] = cert.to_group()       # the runtime's checks read it
    simulated = Simulated({}, {})
    plan = getattr(problem, "simulation", None)
    if plan is not None and cert.passed:
        if isinstance(plan, SimulationPlan):
            extra = None if kind.indexes is None else partial(kind.indexes, problem, solution)
            simulated = staged("simulate", simulate_into, root, plan, str(path), extra)
        else:
            from synth.explicit_runs import simulate_explicit_into
            simulated = staged("simulate", simulate_explicit_into, root, plan, str(path))
        for case, reason in simulated.diverged.items():
            cert.checks[f"simulation_{case}_finite"] = False
            cert.notes.append(f"simulation case '{case}' diverged: {reason}")
        root.attrs["verified"] = cert.passed
        root.items["certificate"] = cert.to_group()
    write_artifact(path, root, sign_key)
    try:
        load(path, allow_unverified=not cert.passed, key=sign_key)
    except ArtifactError as exc:
        path.unlink()
        raise ArtifactError(f"{spec_path}: the runtime refuses the artifact built from it: {exc}") from None
    return BuildReport(str(spec_path), str(path), kind.name, kind.describe(problem, solution, cert),
                       cert.passed, cert.failed_checks, simulated.indexes, simulated.diverged)


def simulate_into(root: Group, plan, path: str, extra_indexes=None) -> Simulated:
    """Run every case of ``plan`` with the controller the runtime reads from ``root``.

    ``extra_indexes(plant, result) -> dict``, if given (the kind's ``indexes`` hook bound to
    its problem and solution), adds indexes to the standard ones of each case.  A run that
    breaks down numerically is recorded as diverged, with the reason, and stores no data.
    The cases run side by side where they may (:func:`run_cases`).
    """
    controller = controller_from_artifact(Artifact(path, root))
    group = root.group("simulation")
    group.items["plant"] = robot_to_group(plan.plant)
    simulated = Simulated({}, {})
    for (name, scenario), result in zip(plan.cases, run_cases(controller, plan.plant, plan.cases)):
        if result is None:
            try:
                result = run(controller, plan.plant, scenario)
            except OWN_ERRORS:
                raise
            except NUMERICAL_ERRORS as exc:
                simulated.diverged[name] = describe_error(exc)
                continue
        case_indexes = dict(result.indexes)
        if extra_indexes is not None:
            case_indexes.update(extra_indexes(plan.plant, result))
        case = Group(dict(case_indexes), {**result_to_items(result), "scenario": scenario_to_group(scenario)})
        group.items[name] = case
        simulated.indexes[name] = case_indexes
    return simulated


#: What the forked processes of :func:`run_cases` read: (controller, plant, scenarios).
_FORKED: tuple = ()
#: Environment variable capping the processes of :func:`run_cases` (a positive whole number;
#: unset: one per core; 1: the cases one after the other, e.g. when other jobs hold the cores).
PROCESSES_VARIABLE = "SYNTH_BUILD_PROCESSES"


def case_processes() -> int:
    """The most processes :func:`run_cases` may use (:data:`PROCESSES_VARIABLE`)."""
    text = os.environ.get(PROCESSES_VARIABLE, "").strip()
    if not text:
        return os.cpu_count() or 1
    if not text.isdigit() or int(text) < 1:
        raise SpecError(f"environment variable {PROCESSES_VARIABLE}={text!r} is not a positive "
                        "whole number", file="environment")
    return int(text)


def run_cases(controller, plant, cases) -> list:
    """The :class:`~runtime.sim.Result` of every case, the first run here and the others in
    forked processes meanwhile (at most :func:`case_processes` processes in all, this one
    included), or None for a case to run here.

    Every case is None (all run here, one after the other) with one case or one process
    allowed, where ``fork`` is unavailable, in a daemon process, with other threads running (a
    fork copies only the calling thread) or when the pool could not start; a case whose run
    raised, or whose process died, is None too: run again here, it raises or diverges as it
    would have.  Each run starts from ``controller.reset()`` on its own copy of the
    controller (the forks are taken before the first case runs here), so the results are
    those of the runs one after the other.  (``concurrent.futures`` and ``multiprocessing``
    are imported only when the cases do run side by side.)
    """
    global _FORKED
    workers = min(len(cases), case_processes())
    if workers < 2:
        return [None] * len(cases)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    if "fork" not in multiprocessing.get_all_start_methods() or multiprocessing.current_process().daemon \
            or threading.active_count() > 1:
        return [None] * len(cases)
    _FORKED = (controller, plant, [scenario for _, scenario in cases])
    try:
        with ProcessPoolExecutor(workers - 1, mp_context=multiprocessing.get_context("fork")) as pool:
            futures = [pool.submit(_case, index) for index in range(1, len(cases))]
            results = [_case(0)]                    # this process's share, meanwhile
            for future in futures:
                try:
                    results.append(future.result())
                except BrokenProcessPool:           # e.g. killed for memory: run here instead
                    results.append(None)
            return results
    except (BrokenProcessPool, OSError):            # the pool could not start
        return [None] * len(cases)
    finally:
        _FORKED = ()


def _case(index: int):
    """The run of case ``index`` of :data:`_FORKED` (here or in a forked process), None if
    it raised."""
    controller, plant, scenarios = _FORKED
    try:
        return run(controller, plant, scenarios[index])
    except Exception:                     # noqa: BLE001 - the case is run again in the parent
        return None


def specs_in(target: str | Path) -> list[Path]:
    """A spec file, or every ``*.yaml`` in a folder (sorted)."""
    target = Path(target)
    if target.is_dir():
        found = sorted(target.glob("*.yaml"))
        if not found:
            raise SpecError(f"no *.yaml specs in folder {target}")
        return found
    return [target]
