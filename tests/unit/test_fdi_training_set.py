"""The training set of ``fdi_cooperative`` (Sect. 8.6.1): paths with their own durations, loads
and fault times, the MLP/RBF split, held-out paths, one training per configuration
(``training_key``, deterministic), and the Table 8.1 sets of ``campaigns/ch8_table_8_1.yaml``."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from synth.kinds import KINDS
from synth.methods import fdi
from synth.problems.fdi_campaign import load_campaign_sets
from synth.problems.fdi_design import with_load_mass
from synth.spec import SpecError, parse_spec
from tests.unit.kind_spec_helpers import dump
from tests.unit.test_fdi_kind import SMALL

ROOT = Path(__file__).resolve().parents[2]
TINY = copy.deepcopy(SMALL)
TINY["path"]["duration"] = 0.2
TINY["training"].update(hidden=3, centres_per_class=1, fault_window=0.05)
TINY["training"]["paths"][0].update(duration=0.2)
TINY["training"]["paths"][1].update(duration=0.2, fault_times=[0.1], load_mass=0.45)


def problem_of(data: dict):
    return KINDS["fdi_cooperative"].read_problem(parse_spec(dump(data), "t.yaml"))


def test_paths_split_between_the_networks_and_keep_their_loads():
    tr = problem_of(TINY).training
    mlp, rbf = tr.mlp_runs(), tr.rbf_runs(6)
    assert [(r.duration, r.load_mass, r.fault) for r in mlp] == [(0.2, 0.025, None)]
    assert len(rbf) == 1 + 12 and rbf[0].fault is None and rbf[0].load_mass == 0.45
    faulty = rbf[1:]
    assert [(f.fault.type, f.fault.joint) for f in faulty[:7]] == \
        [("free", j) for j in range(6)] + [("locked", 0)]
    assert all(f.length == pytest.approx(0.15) and f.fault.time == 0.1 for f in faulty)
    # the design path first among the held-out ones (rad in storage)
    np.testing.assert_allclose(tr.held_out, [[0.25, 0.40, np.deg2rad(10.0), 0.2, 0.025]], rtol=1e-15)


def test_load_mass_keeps_the_geometry():
    chain = problem_of(TINY).hybrid.chain
    heavy = with_load_mass(chain, 0.45)
    assert heavy.load.mass == 0.45
    assert heavy.load.inertia == pytest.approx(chain.load.inertia * 18.0, rel=1e-14)  # 0.45 / 0.025
    np.testing.assert_array_equal(heavy.grasps, chain.grasps)
    np.testing.assert_array_equal(heavy.bases, chain.bases)
    assert with_load_mass(chain, chain.load.mass) is chain


def test_training_key_follows_what_the_training_reads():
    base = fdi.training_key(problem_of(TINY))
    other_path = {**TINY, "path": {**TINY["path"], "end": [0.24, 0.39, 5.0], "duration": 0.3}}
    other_d = {**TINY, "training": {**TINY["training"], "d": 4}}
    held = {**TINY, "training": {**TINY["training"],
                                 "held_out": [{"end": [0.2, 0.38, 3.0], "duration": 0.5}]}}
    assert {fdi.training_key(problem_of(x)) for x in (other_path, other_d, held)} == {base}
    changed = [{**TINY, "training": {**TINY["training"], "seed": 1}},
               {**TINY, "detection": {**TINY["detection"], "noise_std": 2e-4}},
               {**TINY, "control": {**TINY["control"], "Kp": [901.0, 900.0, 9.0]}},
               {**TINY, "training": {**TINY["training"], "fault_window": 0.06}}]
    keys = {fdi.training_key(problem_of(x)) for x in changed}
    assert base not in keys and len(keys) == len(changed)


def test_one_training_per_configuration_and_it_is_deterministic():
    """The second design of the same training reuses the first's networks; a fresh training
    (no cache) gives bit-identical weights."""
    problem = problem_of(TINY)
    other = problem_of({**TINY, "path": {**TINY["path"], "duration": 0.3},
                        "reconfiguration": {"strategy": "cubic", "duration": 0.5}})
    first = fdi.train_networks(problem)
    assert fdi.train_networks(other) is first
    fresh = fdi._train(problem, first.key)
    for a, b in zip(first.perceptrons, fresh.perceptrons):
        for name in fdi.PERCEPTRON_FIELDS:
            np.testing.assert_array_equal(getattr(a.network, name), getattr(b.network, name))
    for name in fdi.RBF_FIELDS:
        np.testing.assert_array_equal(getattr(first.rbf.network, name), getattr(fresh.rbf.network, name))
    np.testing.assert_array_equal(first.residual_scale, fresh.residual_scale)


@pytest.mark.parametrize("change, key", [
    (lambda t: t["paths"][0].update(fault_times=[0.1]), "paths"),           # every path faulty
    (lambda t: t["paths"][1].pop("fault_times"), "paths"),                  # none faulty
    (lambda t: t["paths"][1].update(fault_times=[0.195]), "fault_times"),   # not before the end
    (lambda t: t["paths"][0].update(load_mass=-1.0), "load_mass"),
    (lambda t: t.update(held_out=[{"end": [2.0, 2.0, 0.0], "duration": 1.0}]), "end"),
    (lambda t: t.update(paths=[t["paths"][0]] * 50 + [t["paths"][1]]), "paths"),
])
def test_bad_training_set_is_one_line_spec_error(change, key):
    data = copy.deepcopy(TINY)
    change(data["training"])
    with pytest.raises(SpecError, match=key) as err:
        problem_of(data)
    assert "\n" not in str(err.value)


def test_table_8_1_sets_are_the_book_scale():
    """Three sets of 360 faulty and 15 fault-free runs; set 3 flies set 2's paths with set 1's
    load (Sect. 8.6.2); fault times are the fractions of each path's duration."""
    design = problem_of(TINY).hybrid
    sets = load_campaign_sets(ROOT / "campaigns" / "ch8_table_8_1.yaml", design)
    assert [s.name for s in sets] == ["set1", "set2", "set3"]
    assert [s.paths[0].load_mass for s in sets] == [0.45, 0.025, 0.45]
    assert [(p.end, p.duration) for p in sets[2].paths] == [(p.end, p.duration) for p in sets[1].paths]
    for s in sets:
        jobs = s.jobs("a.h5", range(6), seed=7)
        assert len(jobs) == 375 and sum(j.fault is None for j in jobs) == 15
        assert sorted(j.seed for j in jobs) == list(range(7, 7 + 375))
        first = s.paths[0]
        times = sorted({j.fault.time for j in jobs if j.fault is not None and j.path == first})
        np.testing.assert_allclose(times, np.array([0.2, 0.3, 0.4, 0.5, 0.6, 0.7]) * first.duration,
                                   rtol=1e-12)


@pytest.mark.parametrize("text, key", [
    ("fault_fractions: [0.5, 1.0]\nfault_free: 1\nsets: []\n", "fault_fractions"),
    ("fault_fractions: [0.5]\nfault_free: 1\nsets:\n  - {name: a, load_mass: 0.1, paths: "
     "[{end: [2.0, 2.0, 0.0], duration: 1.0}]}\n", "end"),
    ("fault_fractions: [0.5]\nfault_free: 1\nsets:\n  - {name: a, load_mass: 0.1, paths: "
     "[{end: [0.2, 0.36, 0.0], duration: 1.0, speed: 2}]}\n", "speed"),
])
def test_bad_campaign_file_is_one_line_spec_error(tmp_path, text, key):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(SpecError, match=key) as err:
        load_campaign_sets(path, problem_of(TINY).hybrid)
    assert "\n" not in str(err.value)
