"""A detection campaign like Table 8.1 (Sect. 8.6.2): runs of an ``fdi_cooperative`` design
with a free-swinging or locked joint at given joints and times, and fault-free runs, each
on the design's path or on another (end pose, duration, load mass: the load/trajectory sets
of Sect. 8.6.2), scored as detected (a fault declared at or after its time), isolated
(declared with the right class and joint), false alarm (declared before the fault, or in a
fault-free run) and time to detection.  Jobs run through ``synth.campaign.run_campaign``;
:func:`load_campaign_sets` reads the sets of a campaign file (``campaigns/ch8_table_8_1.yaml``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from runtime.artifact import read_artifact
from runtime.events import ActuatorFault
from runtime.sim import Scenario, run
from synth.problems.fdi_design import TrainingRun, fault_class, joint_reference, run_design


@dataclass(frozen=True)
class CampaignPath:
    """A load path from the design's start: end pose (m, m, rad), duration (s), load mass (kg)."""

    end: tuple
    duration: float
    load_mass: float


@dataclass(frozen=True)
class CampaignJob:
    """One run of the design stored at ``artifact`` with noise σ, ``seed`` and the fault, on
    ``path`` (None: the design's own path and load)."""

    artifact: str
    fault: ActuatorFault | None
    seed: int = 0
    path: CampaignPath | None = None

    def __str__(self) -> str:
        f = self.fault
        return "fault-free" if f is None else f"{f.type} joint {f.joint + 1} at {f.time:g} s"


@dataclass(frozen=True)
class CampaignRun:
    """The scored run: the true class (2n: none), the declared one (−1: none) and when (s)."""

    true_class: int
    declared: int
    declared_time: float
    fault_time: float

    @property
    def false_alarm(self) -> bool:
        return self.declared >= 0 and (self.true_class < 0 or self.declared_time < self.fault_time)

    @property
    def detected(self) -> bool:
        return self.declared >= 0 and not self.false_alarm

    @property
    def isolated(self) -> bool:
        return self.detected and self.declared == self.true_class


@dataclass(frozen=True)
class CampaignSummary:
    """Rates over the faulty runs (detected, isolated), false alarms over all runs (a fault
    declared in a fault-free run or before the fault) and those of the fault-free runs alone
    (Table 8.1's column), and the mean time to detection (s) of the detected ones."""

    faulty: int
    fault_free: int
    detected: float
    isolated: float
    false_alarms: int
    mean_time_to_detection: float
    fault_free_alarms: int


@lru_cache(maxsize=4)
def _design(path: str):
    from synth.kinds import KINDS

    return KINDS["fdi_cooperative"].load(read_artifact(path))


def run_job(job: CampaignJob) -> CampaignRun:
    """Simulate one job on the closed chain (locks keep the closure) with the design's runtime law."""
    from synth.methods.fdi import runtime_law

    problem, solution = _design(job.artifact)
    design = problem.hybrid
    if job.path is not None:
        path = job.path
        design = run_design(design, TrainingRun(np.array(path.end), path.duration, None,
                                                path.load_mass))
    chain = design.chain
    faults = () if job.fault is None else (job.fault,)
    scenario = Scenario(joint_reference(design), design.duration, design.dt, indexes=(),
                        faults=faults, noise_std=problem.noise_std, seed=job.seed)
    result = run(runtime_law(problem, solution, design), chain, scenario)
    declared = np.asarray(result.logs["fdi_fault"])
    k = np.flatnonzero(declared >= 0)
    true = -1 if job.fault is None else fault_class(job.fault, chain.n)
    return CampaignRun(true, int(declared[k[0]]) if k.size else -1,
                       float(result.t[k[0]]) if k.size else float("nan"),
                       float("inf") if job.fault is None else float(job.fault.time))


def summarize(runs) -> CampaignSummary:
    """The rates of Table 8.1 over scored runs."""
    faulty = [r for r in runs if r.true_class >= 0]
    delays = [r.declared_time - r.fault_time for r in faulty if r.detected]
    return CampaignSummary(len(faulty), len(runs) - len(faulty),
                           float(np.mean([r.detected for r in faulty])) if faulty else float("nan"),
                           float(np.mean([r.isolated for r in faulty])) if faulty else float("nan"),
                           sum(r.false_alarm for r in runs),
                           float(np.mean(delays)) if delays else float("nan"),
                           sum(r.false_alarm for r in runs if r.true_class < 0))


def campaign_jobs(artifact: str, joints, times, types=("free", "locked"), fault_free: int = 1,
                  seed: int = 0, path: CampaignPath | None = None) -> list[CampaignJob]:
    """Every (type, joint, time) fault, then ``fault_free`` runs of distinct noise seeds, on
    ``path`` (None: the design's)."""
    jobs = [CampaignJob(artifact, ActuatorFault(int(j), kind, float(t)), seed + k, path)
            for k, (kind, j, t) in enumerate((kind, j, t) for kind in types for j in joints
                                             for t in times)]
    return jobs + [CampaignJob(artifact, None, seed + len(jobs) + k, path)
                   for k in range(fault_free)]


@dataclass(frozen=True)
class CampaignSet:
    """One load/trajectory set: its paths, the fault times as fractions of each path's
    duration, and the fault-free runs per path (distinct noise seeds)."""

    name: str
    paths: tuple
    fault_fractions: tuple
    fault_free: int

    def jobs(self, artifact: str, joints, seed: int = 0) -> list[CampaignJob]:
        """Per path: the FSJF and LJF at every joint and fault time, then its fault-free runs;
        seeds ``seed``, ``seed`` + 1, … in job order."""
        jobs = []
        for path in self.paths:
            times = [f * path.duration for f in self.fault_fractions]
            jobs += campaign_jobs(artifact, joints, times, fault_free=self.fault_free,
                                  seed=seed + len(jobs), path=path)
        return jobs


#: Largest number of runs of one campaign set.
MAX_SET_RUNS = 5000


def load_campaign_sets(file, design) -> tuple[CampaignSet, ...]:
    """The ``sets`` of a campaign file (``campaigns/ch8_table_8_1.yaml``): top-level
    ``fault_fractions`` (of each path's duration, in (0, 1)) and ``fault_free`` (runs per path),
    and per set a ``name``, a ``load_mass`` (kg) and ``paths`` [{end (m, m, deg), duration (s)}],
    each end checked reachable by ``design`` (a ``HybridProblem``); SpecError naming the key."""
    from synth.spec import load_spec

    root = load_spec(file).root
    fractions = root.vector("fault_fractions", None, min=0.0, strict_min=True)
    if np.any(fractions >= 1.0):
        raise root.error(f"fault fraction {fractions.max():g} is not below 1", "fault_fractions",
                         "fractions of the path's duration in (0, 1)")
    fault_free = root.integer("fault_free", min=0, max=100)
    sets = []
    for item in root.sections("sets", min_count=1):
        name = item.string("name")
        mass = item.number("load_mass", min=0.0, strict_min=True, max=100.0, unit="kg")
        paths = []
        for path in item.sections("paths", min_count=1):
            pose = path.vector("end", 3, unit="m, m, deg")
            end = (float(pose[0]), float(pose[1]), float(np.deg2rad(pose[2])))
            duration = path.number("duration", min=0.0, strict_min=True, max=10.0, unit="s")
            path.finish()
            try:
                design.chain.configuration(np.array(end), design.elbows)
            except ValueError as exc:
                raise path.error(str(exc), "end", "a load pose both arms reach") from None
            paths.append(CampaignPath(end, duration, mass))
        item.finish()
        runs = len(paths) * (2 * design.chain.n * len(fractions) + fault_free)
        if runs > MAX_SET_RUNS:
            raise item.error(f"{runs} runs", "paths", f"at most {MAX_SET_RUNS} runs per set")
        sets.append(CampaignSet(name, tuple(paths), tuple(float(f) for f in fractions), fault_free))
    root.finish()
    return tuple(sets)
