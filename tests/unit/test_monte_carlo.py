"""Monte Carlo campaigns (``synth.monte_carlo``, ``synth campaign``).

The artifact is ``specs/ch6_motivation.yaml`` (Sect. 6.2) cut to 0.6 s with its fault case at
0.3 s, built once for the module.  Every finished run is checked against ``runtime.sim.run``
of the scenario the test builds itself from the drawn values (fault event, seed, noise,
payload), not through the module.  The same runs are compared in this process, in a 2-worker
pool (through the CLI) and on a local Dask cluster.  The campaign's runs are batched
(``runtime.batch_sim``): each equals its run alone to 1e-12, and the runs of a campaign
that cannot be batched are run one by one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

import runtime
from runtime.events import ActuatorFault
from runtime.sim import run
from synth.build import build
from synth.cli import main
from synth.errors import SpecError
from synth.monte_carlo import DIVERGED, load_campaign, run_monte_carlo, write_results
from synth.show import stored_cases

REPO = Path(__file__).resolve().parents[2]
DT = 1e-3
CAMPAIGN = """\
artifact: art/ch6_short.h5
case: joint2_free
runs: 6
seed: 7
vary:
  fault_time: {uniform: [0.1, 0.5]}
  fault_joint: {choice: [1, 2, 3]}
  payload: {uniform: [0.0, 0.2]}
  noise_std: {choice: [1.0e-4, 1.0e+6]}     # the second diverges at once
  noise_seed: true
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """A folder with the short artifact under art/ and the campaign file."""
    root = tmp_path_factory.mktemp("mc")
    spec = yaml.safe_load((REPO / "specs" / "ch6_motivation.yaml").read_text(encoding="utf-8"))
    spec["name"] = "ch6_short"
    spec["simulation"].update(duration=0.6, index_horizon=0.6,
                              cases={"joint2_free": {"faults": [{"joint": 2, "type": "free", "at": 0.3}]}})
    (root / "ch6_short.yaml").write_text(yaml.safe_dump(spec), encoding="utf-8")
    build(root / "ch6_short.yaml", root / "art")
    (root / "campaign.yaml").write_text(CAMPAIGN, encoding="utf-8")
    return root


@pytest.fixture(scope="module")
def serial(folder):
    """The campaign run in this process, and the content hash of its result file."""
    result = run_monte_carlo(load_campaign(folder / "campaign.yaml"), workers=1)
    return result, write_results(folder / "serial.h5", result)


def variant(folder: Path, name: str, old: str, new: str) -> Path:
    """The campaign file with ``old`` replaced by ``new``."""
    assert old in CAMPAIGN
    path = folder / f"{name}.yaml"
    path.write_text(CAMPAIGN.replace(old, new), encoding="utf-8")
    return path


def test_same_file_same_draws_another_seed_other_draws(folder):
    first, again = (load_campaign(folder / "campaign.yaml").jobs() for _ in range(2))
    assert first == again
    other = load_campaign(variant(folder, "seed8", "seed: 7", "seed: 8")).jobs()
    assert [j.fault_time for j in other] != [j.fault_time for j in first]
    assert {j.noise_seed for j in other}.isdisjoint({j.noise_seed for j in first})
    # each variable has its own stream: dropping the payload leaves the fault times as drawn
    fewer = load_campaign(variant(folder, "nopayload", "  payload: {uniform: [0.0, 0.2]}\n", "")).jobs()
    assert [j.fault_time for j in fewer] == [j.fault_time for j in first]
    assert all(j.payload is None for j in fewer)


def test_draws_lie_in_their_ranges(folder):
    jobs = load_campaign(folder / "campaign.yaml").jobs()
    assert all(0.1 <= j.fault_time <= 0.5 and 0.0 <= j.payload <= 0.2 for j in jobs)
    assert {j.fault_joint for j in jobs} <= {1, 2, 3} and {j.noise_std for j in jobs} <= {1e-4, 1e6}
    assert len({j.fault_time for j in jobs}) == len(jobs)


def test_each_run_is_the_simulation_of_its_drawn_scenario(folder, serial):
    result, _ = serial
    artifact = runtime.read_artifact(folder / "art" / "ch6_short.h5")
    controller = runtime.load(folder / "art" / "ch6_short.h5")
    plant, cases = stored_cases(artifact)
    base = dict(cases)["joint2_free"]
    finished = [(job, o) for job, o in zip(result.jobs, result.outcomes) if o.ok]
    assert 2 <= len(finished) < len(result.jobs)                # some runs diverge, some finish
    for job, outcome in finished:
        scenario = dataclasses.replace(base, faults=(ActuatorFault(job.fault_joint - 1, "free", job.fault_time),),
                                       noise_std=1e-4, seed=job.noise_seed)
        reference = run(controller, plant.with_payload(0.05 + job.payload), scenario)
        # the runs are advanced as one batch (runtime.batch_sim): equal to the run alone to rounding
        assert outcome.value.indexes == pytest.approx(
            {k: reference.indexes[k] for k in ("L2", "E_tau", "final_position_error")}, rel=1e-12, abs=0)
        [event] = reference.events
        assert (event.what, event.joint) == ("fault_free", job.fault_joint - 1)
        # the fault acts from the first integration sample at or after the drawn time
        assert outcome.value.first_fault == event.time == pytest.approx(np.ceil(job.fault_time / DT - 1e-9) * DT)
    assert len({o.value.indexes["L2"] for _, o in finished}) == len(finished)


def test_diverging_runs_are_counted_not_raised(serial):
    result, _ = serial
    diverging = [job.noise_std == 1e6 for job in result.jobs]
    assert [o.error == DIVERGED for o in result.outcomes] == diverging
    assert result.diverged == sum(diverging) and not result.failed
    stats = result.summary()["L2"]
    values = result.index("L2")
    assert np.isnan(values[diverging]).all()
    assert stats.count == len(result.jobs) - sum(diverging)
    assert stats.mean == pytest.approx(np.nanmean(values)) and stats.max == np.nanmax(values)
    assert stats.std == pytest.approx(np.nanstd(values, ddof=1))


def test_cli_with_two_workers_writes_the_same_file(folder, serial, capsys):
    result, digest = serial
    out = folder / "pool.h5"
    assert main(["campaign", str(folder / "campaign.yaml"), "--out", str(out), "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert sum(line.startswith("[") for line in text.splitlines()) == 6
    assert f"diverged {result.diverged}, failed 0" in text and "L2" in text
    with h5py.File(out, "r") as handle:
        assert handle.attrs["content_sha256"] == digest       # every dataset and attribute equal
        assert handle.attrs["format"] == "synth-campaign"
        np.testing.assert_array_equal(handle["runs/fault_time"][()], [j.fault_time for j in result.jobs])
        np.testing.assert_array_equal(handle["runs/indexes/L2"][()], result.index("L2"))
        assert handle["summary"].attrs["diverged"] == result.diverged
        assert handle["campaign"].asstr()[()] == CAMPAIGN


def test_dask_cluster_gives_the_same_outcomes(folder, serial, cluster):
    result, _ = serial
    on_cluster = run_monte_carlo(load_campaign(folder / "campaign.yaml"), scheduler=cluster.scheduler_address)
    assert on_cluster.outcomes == result.outcomes


@pytest.mark.parametrize("old, new, line, path", [
    ("  payload:", "  paylod:", 8, "vary.paylod"),
    ("seed: 7\n", "seed: 7\nworkers: 2\n", 5, "workers"),
    ("[0.1, 0.5]", "[0.1, 0.9]", 6, "vary.fault_time.uniform"),     # beyond the 0.6 s simulated
    ("[0.1, 0.5]", "[0.5, 0.1]", 6, "vary.fault_time.uniform"),
    ("{uniform: [0.1, 0.5]}", "{uniform: [0.1, 0.5], choice: [0.2]}", 6, "vary.fault_time"),
    ("[1, 2, 3]", "[1, 4]", 7, "vary.fault_joint.choice.1"),
    ("[1, 2, 3]", "[1.5]", 7, "vary.fault_joint.choice.0"),
    ("{choice: [1, 2, 3]}", "{uniform: [1, 3]}", 7, "vary.fault_joint"),
    ("[0.0, 0.2]", "[-0.1, 0.2]", 8, "vary.payload.uniform.0"),
    ("case: joint2_free", "case: nominal", 2, "case"),
    ("runs: 6", "runs: 0", 3, "runs"),
    ("art/ch6_short.h5", "art/missing.h5", 1, "artifact"),
])
def test_bad_campaign_file_names_its_line(folder, old, new, line, path):
    bad = variant(folder, "bad", old, new)
    with pytest.raises(SpecError) as error:
        load_campaign(bad)
    assert (error.value.file, error.value.line, error.value.path) == (str(bad), line, path)


def test_cli_bad_file_is_one_line_and_exit_2(folder, capsys):
    bad = variant(folder, "bad_cli", "  payload:", "  paylod:")
    assert main(["campaign", str(bad), "--out", str(folder / "never.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"{bad}:8 at 'vary.paylod': unknown key" in err
    assert not (folder / "never.h5").exists()


def test_the_bundled_campaign_reads_against_its_golden_artifact():
    """campaigns/ch6_fault_times.yaml names a stored case of the golden ch6_motivation and
    draws its 100 runs inside the stated ranges."""
    campaign = load_campaign(REPO / "campaigns" / "ch6_fault_times.yaml")
    jobs = campaign.jobs()
    assert campaign.case == "joint2_free_at_2p2s" and len(jobs) == 100
    assert all(1.5 <= j.fault_time <= 3.0 and j.fault_joint in (1, 2, 3) and 0.0 <= j.payload <= 0.2
               for j in jobs)


BUNDLED_N10 = sorted((REPO / "campaigns").glob("ch6_*_n10.yaml"))


@pytest.mark.parametrize("path", BUNDLED_N10, ids=lambda p: p.stem)
def test_the_table_campaigns_read_against_their_artifacts(path):
    """The N = 10 campaigns of Tables 6.5-6.6 name a stored case of their artifact (a golden,
    or the benchmark build they say to make first) and draw 10 runs with the payload in
    [0, 0.02] kg and a noise seed each."""
    artifact = yaml.safe_load(path.read_text())["artifact"]
    if not (path.parent / artifact).exists():
        assert artifact.startswith("../benchmarks/out/")       # built by the benchmark only
        pytest.skip(f"{artifact} is built by its benchmark spec")
    jobs = load_campaign(path).jobs()
    assert len(jobs) == 10 and len({j.noise_seed for j in jobs}) == 10
    assert all(0.0 <= j.payload <= 0.02 and j.noise_std == 1e-4 for j in jobs)
