"""The artifact contract (DESIGN.md, format_version 2): round trip, refusals, atomic writes.

Every refusal is checked for the reason it gives, not only for the exception type: a user
told "hash mismatch" about a file that is merely truncated would look for the wrong fault.
"""

from __future__ import annotations

import os
import re

import h5py
import numpy as np
import pytest

import runtime
import synth.artifact as writer
from runtime.artifact import FORMAT, FORMAT_VERSION, HASH_ATTR, Group, content_hash, read_artifact
from runtime.errors import ArtifactError
from synth.artifact import new_root, write_artifact

SPEC_SHA = "0123456789abcdef" * 4


def sample_tree(verified: bool = True) -> Group:
    """A tree with every value type the contract allows, nested three groups deep."""
    root = new_root("hinf", "round_trip", SPEC_SHA, verified)
    root.attrs.update({"a_float": 0.1, "an_int": 7, "a_bool": False, "a_string": "γ-iteration",
                       "strings": ["x", "ẋ", "y"]})
    root.items["spec"] = "kind: hinf\nname: round_trip\n"
    solution = root.group("solution")
    solution.attrs.update({"gamma": 1.25, "gamma_bound": 1.3})
    solution.items["K"] = Group({"dt": 1e-3}, {"A": np.array([[-1.0, 2.0], [0.5, -3.0]]),
                                               "B": np.array([[1.0], [0.0]])})
    deep = root.group("problem/extra/deeper")
    deep.attrs["names"] = ["rho_1", "rho_2"]
    deep.items["stack"] = np.arange(24, dtype=float).reshape(2, 3, 4)
    deep.items["counts"] = np.array([1, 2, 3], dtype=np.int32)        # widened to int64
    deep.items["mask"] = np.array([True, False, True])
    deep.items["basis"] = ["1", "sin(q2)", "cos(q2)"]
    deep.items["scalar"] = 3.5
    deep.items["label"] = "ünïcode"
    root.items["certificate"] = Group({"passed": verified})
    return root


def written(tmp_path, root: Group | None = None, name: str = "a.h5"):
    path = tmp_path / name
    digest = write_artifact(path, sample_tree() if root is None else root)
    return path, digest


# -- round trip ---------------------------------------------------------------------------

def test_round_trip_keeps_every_value_and_type(tmp_path):
    path, digest = written(tmp_path)
    art = read_artifact(path)
    root = art.root

    assert re.fullmatch(r"[0-9a-f]{64}", digest)
    assert root.attrs[HASH_ATTR] == digest == content_hash(root)
    assert root.attrs["format"] == "synth-artifact"
    assert int(root.attrs["format_version"]) == 2
    assert art.kind == "hinf" and art.verified is True
    assert root.attrs["name"] == "round_trip" and root.attrs["spec_sha256"] == SPEC_SHA

    assert root.attrs["a_float"] == 0.1 and isinstance(float(root.attrs["a_float"]), float)
    assert root.attrs["an_int"] == 7 and np.asarray(root.attrs["an_int"]).dtype == np.int64
    assert np.asarray(root.attrs["a_bool"]).dtype == bool and not root.attrs["a_bool"]
    assert root.attrs["a_string"] == "γ-iteration"
    assert tuple(root.attrs["strings"]) == ("x", "ẋ", "y")
    assert root.get("spec") == "kind: hinf\nname: round_trip\n"

    assert root.get("solution").attrs["gamma"] == 1.25
    assert root.get("solution/K").attrs["dt"] == 1e-3
    np.testing.assert_array_equal(root.get("solution/K/A"), [[-1.0, 2.0], [0.5, -3.0]])
    assert root.get("solution/K/B").shape == (2, 1)

    deep = root.get("problem/extra/deeper")
    assert isinstance(deep, Group)
    assert tuple(deep.attrs["names"]) == ("rho_1", "rho_2")
    stack = deep.items["stack"]
    assert stack.dtype == np.float64 and stack.shape == (2, 3, 4) and stack.flags.c_contiguous
    assert stack[1, 2, 3] == 23.0
    assert deep.items["counts"].dtype == np.int64 and deep.items["counts"].tolist() == [1, 2, 3]
    assert deep.items["mask"].dtype == bool and deep.items["mask"].tolist() == [True, False, True]
    assert tuple(deep.items["basis"]) == ("1", "sin(q2)", "cos(q2)")
    assert float(deep.items["scalar"]) == 3.5
    assert deep.items["label"] == "ünïcode"


def test_tree_read_back_equals_tree_written(tmp_path):
    original = sample_tree()
    path, _ = written(tmp_path, original)
    back = read_artifact(path).root

    def same(a, b, where="/"):
        assert isinstance(b, Group) == isinstance(a, Group), where
        if isinstance(a, Group):
            assert set(a.attrs) == set(b.attrs), where
            assert set(a.items) == set(b.items), where
            for k in a.attrs:
                same_value(a.attrs[k], b.attrs[k], f"{where}@{k}")
            for k in a.items:
                same(a.items[k], b.items[k], f"{where}{k}/")
        else:
            same_value(a, b, where)

    def same_value(a, b, where):
        if isinstance(a, str):
            assert b == a, where
        elif isinstance(a, (list, tuple)):
            assert tuple(b) == tuple(a), where
        else:
            np.testing.assert_array_equal(np.asarray(b), np.asarray(a), err_msg=where)

    same(original, back)


def test_hash_is_deterministic_and_covers_the_content(tmp_path):
    _, first = written(tmp_path, name="a.h5")
    _, second = written(tmp_path, name="b.h5")
    assert first == second                      # no wall-clock time or file name inside
    changed = sample_tree()
    changed.get("problem/extra/deeper").items["stack"][0, 0, 0] = 1e-300
    assert content_hash(changed) != first
    renamed = sample_tree()
    renamed.get("solution").attrs["gamma_bound"] = 1.3000000000000003
    assert content_hash(renamed) != first


# -- refusals -----------------------------------------------------------------------------

@pytest.mark.parametrize("fraction", [0.0005, 0.01, 0.1, 0.5, 0.9, 0.999])
def test_truncated_file_is_refused(tmp_path, fraction):
    path, _ = written(tmp_path)
    data = path.read_bytes()
    cut = max(1, int(len(data) * fraction))
    assert cut < len(data)
    path.write_bytes(data[:cut])
    with pytest.raises(ArtifactError, match="truncated or corrupt|hash mismatch"):
        read_artifact(path)


def test_file_cut_by_one_byte_is_refused(tmp_path):
    path, _ = written(tmp_path)
    path.write_bytes(path.read_bytes()[:-1])
    with pytest.raises(ArtifactError, match="truncated or corrupt|hash mismatch"):
        read_artifact(path)


@pytest.mark.parametrize("content", [
    b"",
    bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8)),
    b"kind: hinf\nname: not an artifact\n",
    b"\x89HDF\r\n\x1a\n" + b"\x00" * 64,          # an HDF5 signature and nothing behind it
], ids=["empty", "random-bytes", "text", "bare-signature"])
def test_non_hdf5_content_is_refused(tmp_path, content):
    path = tmp_path / "x.h5"
    path.write_bytes(content)
    with pytest.raises(ArtifactError, match="not a readable HDF5 file"):
        read_artifact(path)


def test_foreign_hdf5_without_format_attribute_is_refused(tmp_path):
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("data", data=np.ones(3))
        f.attrs["kind"] = "hinf"
    with pytest.raises(ArtifactError, match="not a synth artifact"):
        read_artifact(path)


def test_hdf5_with_another_format_name_is_refused(tmp_path):
    root = sample_tree()
    root.attrs["format"] = "other-tool"
    path, _ = written(tmp_path, root)
    with pytest.raises(ArtifactError, match="not a synth artifact.*other-tool"):
        read_artifact(path)


@pytest.mark.parametrize("version", [0, 1, 3, 99, "x", 2.0])
def test_wrong_format_version_is_refused_as_such(tmp_path, version):
    root = sample_tree()
    root.attrs["format_version"] = version   # hashed correctly: only the version is wrong
    path, _ = written(tmp_path, root)
    with pytest.raises(ArtifactError, match=f"format_version {version!r} is not supported"):
        read_artifact(path)


@pytest.mark.parametrize("version", [0, 1])
def test_artifact_of_an_older_format_says_to_rebuild(tmp_path, version):
    root = sample_tree()
    root.attrs["format_version"] = version
    path, _ = written(tmp_path, root)
    with pytest.raises(ArtifactError, match="older synth: rebuild it from its spec with 'synth build'"):
        read_artifact(path)


def test_missing_format_version_is_refused(tmp_path):
    root = sample_tree()
    del root.attrs["format_version"]
    path, _ = written(tmp_path, root)
    with pytest.raises(ArtifactError, match="format_version"):
        read_artifact(path)


def _tamper_dataset(f):
    ds = f["solution/K/A"]
    ds[0, 0] = ds[0, 0] + 1e-12


def _tamper_string_dataset(f):
    del f["spec"]
    f.create_dataset("spec", data="kind: hinf\nname: evil\n", dtype=h5py.string_dtype("utf-8"))


def _tamper_attribute(f):
    f["solution"].attrs["gamma"] = 0.5


def _tamper_root_attribute(f):
    f.attrs["name"] = "someone_else"


def _tamper_verified(f):
    f.attrs["verified"] = np.bool_(True)


def _add_dataset(f):
    f["solution"].create_dataset("extra", data=np.zeros(2))


def _add_attribute(f):
    f["solution/K"].attrs["note"] = "added later"


def _add_group(f):
    f.create_group("problem/extra/deeper/more")


def _delete_dataset(f):
    del f["problem/extra/deeper/mask"]


def _delete_attribute(f):
    del f["solution"].attrs["gamma_bound"]


def _delete_hash(f):
    del f.attrs[HASH_ATTR]


def _replace_hash(f):
    f.attrs[HASH_ATTR] = "0" * 64


@pytest.mark.parametrize("edit", [
    _tamper_dataset, _tamper_string_dataset, _tamper_attribute, _tamper_root_attribute,
    _add_dataset, _add_attribute, _add_group, _delete_dataset, _delete_attribute,
    _delete_hash, _replace_hash,
], ids=lambda f: f.__name__.lstrip("_"))
def test_edited_file_is_refused_with_hash_mismatch(tmp_path, edit):
    path, _ = written(tmp_path)
    with h5py.File(path, "r+") as f:
        edit(f)
    with pytest.raises(ArtifactError, match="content hash mismatch"):
        read_artifact(path)
    with pytest.raises(ArtifactError, match="content hash mismatch"):
        read_artifact(path, allow_unverified=True)


def test_flipping_verified_to_true_does_not_pass(tmp_path):
    path, _ = written(tmp_path, sample_tree(verified=False))
    with h5py.File(path, "r+") as f:
        _tamper_verified(f)
    with pytest.raises(ArtifactError, match="content hash mismatch"):
        read_artifact(path)


def test_unverified_artifact_needs_explicit_permission(tmp_path):
    path, digest = written(tmp_path, sample_tree(verified=False))
    with pytest.raises(ArtifactError, match=r"certificate failed.*allow_unverified=True"):
        read_artifact(path)
    art = read_artifact(path, allow_unverified=True)
    assert art.verified is False
    assert art.root.attrs[HASH_ATTR] == digest
    with pytest.raises(ArtifactError, match="certificate failed"):
        runtime.load(path)


def test_unsupported_value_type_is_refused_as_foreign(tmp_path):
    path = tmp_path / "complex.h5"
    root = sample_tree()
    with h5py.File(path, "w") as f:
        for k, v in root.attrs.items():
            f.attrs[k] = list(v) if isinstance(v, (list, tuple)) else v
        f.create_dataset("z", data=np.array([1 + 2j]))
    with pytest.raises(ArtifactError, match="unsupported value type"):
        read_artifact(path)


def test_error_names_the_file(tmp_path):
    path = tmp_path / "named_file.h5"
    path.write_bytes(b"garbage")
    with pytest.raises(ArtifactError, match="named_file.h5"):
        read_artifact(path)


# -- runtime.load -------------------------------------------------------------------------

def test_runtime_load_of_a_missing_file(tmp_path):
    with pytest.raises(ArtifactError, match="no such artifact file"):
        runtime.load(tmp_path / "absent.h5")
    with pytest.raises(ArtifactError, match="no such artifact file"):
        runtime.load(tmp_path)                  # a folder is not an artifact file


def test_runtime_load_of_a_kind_without_law(tmp_path):
    root = sample_tree()
    root.attrs["kind"] = "no_such_kind"
    path, _ = written(tmp_path, root)
    with pytest.raises(ArtifactError, match="'no_such_kind' has no runtime law"):
        runtime.load(path)


def test_artifact_array_checks_shape_and_finiteness(tmp_path):
    root = sample_tree()
    root.get("solution/K").items["C"] = np.array([[1.0, np.nan]])
    path, _ = written(tmp_path, root)
    art = read_artifact(path)
    np.testing.assert_array_equal(art.array("solution/K/A", (2, 2)), [[-1.0, 2.0], [0.5, -3.0]])
    with pytest.raises(ArtifactError, match="has shape"):
        art.array("solution/K/A", (3, None))
    with pytest.raises(ArtifactError, match="non-finite"):
        art.array("solution/K/C")
    with pytest.raises(ArtifactError, match="not a numeric dataset"):
        art.array("spec")
    with pytest.raises(ArtifactError, match="has no '/solution/K/Z'"):
        art.array("solution/K/Z")


# -- atomic write -------------------------------------------------------------------------

def test_successful_write_leaves_only_the_artifact(tmp_path, monkeypatch):
    renames = []
    real_replace = os.replace

    def spy(src, dst):
        renames.append((os.fspath(src), os.fspath(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(writer.os, "replace", spy)
    target = tmp_path / "out" / "a.h5"          # the folder is created
    write_artifact(target, sample_tree())
    assert sorted(os.listdir(target.parent)) == ["a.h5"]
    assert len(renames) == 1
    src, dst = renames[0]
    assert os.path.dirname(src) == str(target.parent)   # same folder: the rename is atomic
    assert dst == str(target)


def test_overwrite_replaces_the_old_file(tmp_path):
    path, _ = written(tmp_path)
    root = sample_tree()
    root.attrs["name"] = "second"
    write_artifact(path, root)
    assert read_artifact(path).root.attrs["name"] == "second"
    assert os.listdir(tmp_path) == ["a.h5"]


def _old_file(tmp_path):
    path, digest = written(tmp_path)
    return path, digest, path.read_bytes()


def test_unwritable_value_leaves_old_file_intact(tmp_path):
    path, digest, before = _old_file(tmp_path)
    bad = sample_tree()
    bad.group("solution").items["obj"] = np.array([object(), 1.0], dtype=object)
    with pytest.raises(ArtifactError, match="unsupported value type"):
        write_artifact(path, bad)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["a.h5"]
    assert read_artifact(path).root.attrs[HASH_ATTR] == digest


@pytest.mark.parametrize("error", [OSError("disk full"), KeyboardInterrupt()],
                         ids=["OSError", "KeyboardInterrupt"])
def test_failure_midway_through_writing_leaves_old_file_intact(tmp_path, monkeypatch, error):
    path, digest, before = _old_file(tmp_path)
    poison = np.array([4.0, 2.0])
    tree = sample_tree()
    tree.group("zzz_last").items["poison"] = poison   # after other groups have been written
    real_normalize = writer.normalize
    seen = []

    def failing_normalize(value):
        if value is poison:
            assert os.listdir(tmp_path) != ["a.h5"], "the temporary file should exist by now"
            seen.append(True)
            raise error
        return real_normalize(value)

    monkeypatch.setattr(writer, "normalize", failing_normalize)
    with pytest.raises(type(error)):
        write_artifact(path, tree)
    assert seen, "the writer never reached the poisoned value"
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["a.h5"]
    assert read_artifact(path).root.attrs[HASH_ATTR] == digest


def test_failed_first_write_leaves_nothing(tmp_path):
    bad = sample_tree()
    bad.items["obj"] = np.array([object()], dtype=object)
    with pytest.raises(ArtifactError):
        write_artifact(tmp_path / "new.h5", bad)
    assert os.listdir(tmp_path) == []


def test_writer_constants_match_contract():
    assert FORMAT == "synth-artifact" and FORMAT_VERSION == 2 and HASH_ATTR == "content_sha256"
    root = new_root("h2", "n", SPEC_SHA, False)
    assert set(root.attrs) == {"format", "format_version", "kind", "name", "synth_version",
                               "spec_sha256", "verified"}
    assert root.attrs["verified"] is False
