"""The campaign runner: job order kept, failures kept per job, same outcomes in this process,
in a local pool and on a real local Dask cluster; ``synth build --jobs/--scheduler`` on it.

The cluster (two worker processes, one thread each, no dashboard) is the session's
``cluster`` fixture of ``tests/unit/conftest.py``, shared with the Monte Carlo tests.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from synth.campaign import CampaignError, Outcome, run_campaign
from synth.cli import main

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Job:
    """Sleep ``nap`` seconds, then return a seeded random number (or raise if ``fail``)."""

    seed: int
    nap: float = 0.0
    fail: bool = False

    def __str__(self) -> str:
        return f"job{self.seed}"


def draw(job: Job) -> float:
    time.sleep(job.nap)
    if job.fail:
        raise ArithmeticError(f"seed {job.seed} refused\nsecond line not kept")
    return float(np.random.default_rng(job.seed).standard_normal(3).sum())


def jobs(count: int = 8) -> list[Job]:
    """The first job naps longest, so that with two workers it finishes after later ones."""
    naps = np.random.default_rng(1).uniform(0.0, 0.03, count)
    naps[0] = 0.4
    return [Job(seed, float(nap), fail=seed == 3) for seed, nap in enumerate(naps)]


def expected(batch: list[Job]) -> list[Outcome]:
    return [Outcome(str(j), error="ArithmeticError", message=f"seed {j.seed} refused") if j.fail
            else Outcome(str(j), float(np.random.default_rng(j.seed).standard_normal(3).sum()))
            for j in batch]


def test_job_order_kept_whatever_the_completion_order():
    batch, finished = jobs(), []
    outcomes = run_campaign(draw, batch, workers=2,
                            progress=lambda done, total, o: finished.append((done, total, o.label)))
    assert outcomes == expected(batch)
    assert [(d, t) for d, t, _ in finished] == [(d, len(batch)) for d in range(1, len(batch) + 1)]
    labels = [label for _, _, label in finished]
    assert sorted(labels) == sorted(str(j) for j in batch) and labels != [str(j) for j in batch]


def test_failure_is_kept_in_its_outcome_and_the_others_run():
    outcomes = run_campaign(draw, jobs(5), workers=1, label=lambda job: f"seed={job.seed}")
    assert [o.ok for o in outcomes] == [True, True, True, False, True]
    assert outcomes[3] == Outcome("seed=3", None, "ArithmeticError", "seed 3 refused")


def test_in_process_and_pool_give_the_same_outcomes():
    batch = [Job(j.seed, 0.0, j.fail) for j in jobs()]
    assert run_campaign(draw, batch, workers=1) == run_campaign(draw, batch, workers=3) == expected(batch)


def test_job_that_cannot_be_sent_to_a_worker_is_a_failed_outcome():
    outcomes = run_campaign(draw, [Job(0), lambda: None], workers=2, label=lambda job: "x")
    assert outcomes[0].ok and not outcomes[1].ok and outcomes[1].error


def test_bad_worker_count_and_missing_distributed(monkeypatch):
    with pytest.raises(ValueError, match="at least 1"):
        run_campaign(draw, jobs(2), workers=0)
    monkeypatch.setitem(sys.modules, "distributed", None)         # import distributed fails
    with pytest.raises(CampaignError, match="dask\\[distributed\\]"):
        run_campaign(draw, jobs(2), scheduler="tcp://127.0.0.1:1")


def test_unreachable_scheduler_is_a_campaign_error():
    pytest.importorskip("distributed")                           # its settings are in dask.config
    import dask
    with dask.config.set({"distributed.comm.timeouts.connect": "0.5s"}):
        with pytest.raises(CampaignError, match="cannot reach the Dask scheduler"):
            run_campaign(draw, jobs(2), scheduler="tcp://127.0.0.1:9")


def test_dask_cluster_gives_the_same_outcomes(cluster):
    batch, finished = jobs(), []
    outcomes = run_campaign(draw, batch, scheduler=cluster.scheduler_address,
                            progress=lambda done, total, o: finished.append(done))
    assert outcomes == expected(batch) == run_campaign(draw, batch, workers=1)
    assert finished == list(range(1, len(batch) + 1))


def short_spec(name: str, folder: Path) -> Path:
    """A copy of ``specs/<name>.yaml`` simulating 0.3 s instead of several seconds."""
    spec = yaml.safe_load((REPO / "specs" / f"{name}.yaml").read_text(encoding="utf-8"))
    spec["simulation"].update(duration=0.3, index_horizon=0.3)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return path


def test_build_on_the_cluster_reports_the_bad_spec_by_name(cluster, tmp_path, capsys):
    specs = tmp_path / "specs"
    specs.mkdir()
    good = [short_spec("ch2_hinf", specs), short_spec("ch3_game_hinf", specs)]
    bad = specs / "broken.yaml"
    bad.write_text("kind: hinf\nname: broken\ngamma: {min: 1.0}\n", encoding="utf-8")
    out = tmp_path / "out"
    code = main(["build", str(specs), "-o", str(out), "--jobs", "2", "--scheduler", cluster.scheduler_address])
    captured = capsys.readouterr()
    assert code == 2, captured
    assert sorted(p.name for p in out.iterdir()) == ["ch2_hinf.h5", "ch3_game_hinf.h5"]
    assert "Traceback" not in captured.err
    [bad_line] = [line for line in captured.err.splitlines() if line.startswith("[")]
    assert f"{bad}: error:" in bad_line
    done = [line.split(": ")[0].split("] ")[1] for line in captured.out.splitlines() if line.startswith("[")]
    assert sorted(done) == [str(spec) for spec in good], captured.out


@pytest.mark.parametrize("jobs_text", ["0", "-1", "two"])
def test_build_refuses_a_job_count_below_one(jobs_text, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["build", str(tmp_path), "--jobs", jobs_text])
    assert exit_.value.code == 2
    assert "--jobs: expected a whole number of at least 1" in capsys.readouterr().err
