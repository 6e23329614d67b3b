"""Artifacts are untrusted input (issue 15): signatures, re-hashed tampering, reader denial of
service, and a fuzz of structurally wrong but re-hashed trees.

``content_sha256`` is unkeyed, so every tampered file here is re-hashed the way an attacker
would; only the HMAC signature (with a key) or the reader's own checks may refuse it.
"""

from __future__ import annotations

import copy
import functools
import os
import shutil
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import runtime
import runtime.artifact as reader
from runtime.artifact import HASH_ATTR, SIGNATURE_ATTR, Group, content_hash, read_artifact
from runtime.errors import ArtifactError
from synth.artifact import _write_group, write_artifact
from synth.cli import main

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = sorted((ROOT / "artifacts").glob("*.h5"))
KEY = b"correct horse battery staple"


@functools.lru_cache(maxsize=None)
def _golden_read(name: str) -> Group:
    """The golden tree ``name`` as :func:`read_artifact` gives it, read once per session; never
    handed out itself (:func:`golden_tree` copies it)."""
    return read_artifact(ROOT / "artifacts" / f"{name}.h5").root


def golden_tree(name: str) -> Group:
    """A fresh copy of the golden tree ``name``, free to be mutated (the fuzz test reads one
    per example: a deep copy costs a fraction of reading and re-hashing the file)."""
    return copy.deepcopy(_golden_read(name))


def rewritten(tmp_path, root: Group, name: str = "t.h5", key: bytes | None = None) -> Path:
    """``root`` written and re-hashed (and signed with ``key``) as the writer does."""
    path = tmp_path / name
    write_artifact(path, root, key)
    return path


def refusal(path, **kwargs) -> str:
    """The one-line message ``runtime.load`` refuses ``path`` with."""
    with pytest.raises(ArtifactError) as info:
        runtime.load(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


@contextmanager
def no_hang(seconds: int = 60):
    """Fail (rather than hang the suite) if the block blocks for ``seconds``."""
    def hung(*_):
        raise AssertionError(f"blocked for {seconds} s")
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


# -- signatures ---------------------------------------------------------------------------

def test_signed_artifact_loads_with_its_key(tmp_path):
    path = rewritten(tmp_path, golden_tree("ch2_hinf"), key=KEY)
    assert isinstance(read_artifact(path).attrs[SIGNATURE_ATTR], str)
    assert runtime.load(path, key=KEY) is not None
    assert runtime.load(path) is not None              # the hash alone still checks corruption


def test_key_refuses_an_unsigned_artifact(tmp_path):
    path = rewritten(tmp_path, golden_tree("ch2_hinf"))
    assert "not signed" in refusal(path, key=KEY)


def test_key_refuses_a_wrong_key(tmp_path):
    path = rewritten(tmp_path, golden_tree("ch2_hinf"), key=KEY)
    assert "signature does not match" in refusal(path, key=b"another key")


def test_key_refuses_changed_and_rehashed_content(tmp_path):
    root = read_artifact(rewritten(tmp_path, golden_tree("ch2_hinf"), key=KEY)).root
    root.get("solution/Kd/B")[...] *= 1.01             # keep the signature, fix the hash
    root.attrs[HASH_ATTR] = content_hash(root)
    path = tmp_path / "forged.h5"
    with h5py.File(path, "w") as handle:
        _write_group(handle, root)
    assert runtime.load(path) is not None              # the unkeyed hash is no protection
    assert "signature does not match" in refusal(path, key=KEY)


def test_signature_is_outside_the_content_hash():
    root = golden_tree("ch2_hinf")
    digest = content_hash(root)
    root.attrs[SIGNATURE_ATTR] = "0" * 64
    assert content_hash(root) == digest


def test_key_must_be_bytes(tmp_path):
    with pytest.raises(TypeError, match="bytes"):
        runtime.load(GOLDEN[0], key="text")


def test_cli_signs_and_verifies_with_key_files(tmp_path, capsys):
    key_file, wrong = tmp_path / "key", tmp_path / "wrong"
    key_file.write_bytes(KEY)
    wrong.write_bytes(b"x")
    path = rewritten(tmp_path, golden_tree("lpv_wu96"), key=KEY)
    assert main(["verify", "--key-file", str(key_file), str(path)]) == 0
    assert main(["verify", "--key-file", str(wrong), str(path)]) == 2
    assert "signature does not match" in capsys.readouterr().err
    unsigned = rewritten(tmp_path, golden_tree("lpv_wu96"), "unsigned.h5")
    assert main(["verify", "--key-file", str(key_file), str(unsigned)]) == 2


# -- re-hashed tampering the reader refuses -----------------------------------------------

def _unstable_kd(root):
    root.get("solution/Kd/A")[...] *= 3.0


def _no_certificate(root):
    del root.items["certificate"]


def _verified_string(root):
    root.attrs["verified"] = "false"


def _verified_contradicts_certificate(root):
    root.get("certificate").attrs["passed"] = False


def _format_version_string(root):
    root.attrs["format_version"] = "x"


def _name_missing(root):
    del root.attrs["name"]


def _output_scale_missing(root):
    del root.get("problem/computed_torque").attrs["output_scale"]


def _stored_radius_edited(root):
    root.get("certificate").attrs["sampled_spectral_radius"] = 0.5


@pytest.mark.parametrize("edit, reason", [
    (_unstable_kd, "does not stabilize the sampled plant"),
    (_no_certificate, "no '/certificate'"),
    (_verified_string, "root attribute 'verified' is 'false', expected a bool"),
    (_verified_contradicts_certificate, "contradicts '/certificate' passed=False"),
    (_format_version_string, "format_version 'x' is not supported"),
    (_name_missing, "root attribute 'name' is missing"),
    (_output_scale_missing, "'/problem/computed_torque' has no attribute 'output_scale'"),
    (_stored_radius_edited, "sampled_spectral_radius is 0.5"),
], ids=lambda v: v.__name__.lstrip("_") if callable(v) else "")
def test_rehashed_lti_tampering_is_refused(tmp_path, edit, reason):
    root = golden_tree("ch2_hinf")
    edit(root)
    assert reason in refusal(rewritten(tmp_path, root))


@pytest.mark.parametrize("name, path", [("ch3_lpv_sf", "solution/X"), ("lpv_wu96", "solution/X"),
                                        ("lpv_wu96", "solution/Y")])
def test_rehashed_indefinite_lyapunov_matrix_is_refused(tmp_path, name, path):
    root = golden_tree(name)
    root.get(path)[...] *= -1.0
    assert f"'/{path}' is not positive definite at grid point" in refusal(rewritten(tmp_path, root))


def test_rehashed_zero_y_is_refused(tmp_path):
    root = golden_tree("lpv_wu96")
    root.get("solution/Y")[...] = 0.0
    assert "'/solution/Y' is not positive definite" in refusal(rewritten(tmp_path, root))


# -- reader denial of service from small files --------------------------------------------

def base_file(path: Path) -> h5py.File:
    """An HDF5 file with the root attributes of a real artifact, open for adding attacks."""
    handle = h5py.File(path, "w")
    for name, value in golden_tree("lpv_wu96").attrs.items():
        handle.attrs[name] = list(value) if isinstance(value, tuple) else value
    return handle


def test_hard_link_fan_out_is_refused(tmp_path):
    path = tmp_path / "fan.h5"
    with base_file(path) as f:
        levels = [f.create_group(f"g{i}") for i in range(12)]
        levels[-1]["x"] = np.zeros(10)
        for upper, lower in zip(levels, levels[1:]):
            for k in range(10):
                upper[f"l{k}"] = lower
    with no_hang():
        assert "second link to an object already read" in refusal(path)


def test_cycle_back_to_the_root_is_refused(tmp_path):
    path = tmp_path / "cycle.h5"
    with base_file(path) as f:
        f.create_group("a")["up"] = f["/"]
    with no_hang():
        assert "second link" in refusal(path)


def test_external_storage_on_a_fifo_is_refused_without_reading(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    path = tmp_path / "fifo.h5"
    with base_file(path) as f:
        f.create_dataset("d", shape=(1000,), dtype=float, external=[(str(fifo), 0, 8000)])
    with no_hang():
        assert "external storage" in refusal(path)


def test_external_link_is_refused(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["secret"] = np.arange(4.0)
    path = tmp_path / "extlink.h5"
    with base_file(path) as f:
        f["problem"] = h5py.ExternalLink(str(other), "/")
    assert "is an external link" in refusal(path)


def test_soft_link_is_refused(tmp_path):
    path = tmp_path / "soft.h5"
    with base_file(path) as f:
        f["x"] = np.zeros(3)
        f["y"] = h5py.SoftLink("/x")
    assert "is a soft link" in refusal(path)


def test_virtual_dataset_is_refused(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["secret"] = np.arange(4.0)
    path = tmp_path / "vds.h5"
    with base_file(path) as f:
        layout = h5py.VirtualLayout(shape=(4,), dtype=float)
        layout[:] = h5py.VirtualSource(str(other), "secret", shape=(4,))
        f.create_virtual_dataset("v", layout)
    assert "is virtual" in refusal(path)


def test_gzip_bombs_are_refused_before_reading(tmp_path):
    path = tmp_path / "bomb.h5"
    with base_file(path) as f:
        for i in range(8):                               # unwritten chunks: the file stays tiny
            f.create_dataset(f"b{i}", shape=(49_000_000,), dtype=float, compression="gzip",
                             chunks=(1_000_000,), fillvalue=1.0)
    assert path.stat().st_size < 100_000
    assert "too large" in refusal(path)


def test_attribute_sizes_count_towards_the_cap(tmp_path, monkeypatch):
    path = tmp_path / "attrs.h5"
    with base_file(path) as f:
        f.create_group("g").attrs["big"] = np.zeros(8000)
    monkeypatch.setattr(reader, "MAX_BYTES", 60_000)
    assert "too large" in refusal(path)


def test_foreign_attribute_type_is_refused_before_reading(tmp_path):
    path = tmp_path / "compound.h5"
    with base_file(path) as f:
        f.attrs["c"] = np.zeros(2, dtype=[("a", "f8"), ("b", "i4")])
    assert "unsupported value type" in refusal(path)


# -- fuzz: mutated, re-hashed golden trees ------------------------------------------------

FUZZ_EXAMPLES = int(os.environ.get("SYNTH_FUZZ_EXAMPLES", "30"))
TREES = [path.stem for path in GOLDEN]
TRIED = {"inputs": 0}

numbers = st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e300, -1e300, 1e-300, np.nan, np.inf, -np.inf,
                           2.0**63, 7, 0, -3, True, False])
texts = st.text(st.characters(codec="utf-8"), max_size=30) | st.sampled_from(
    ["\x1b[31mred\x1b[0m", "x" * 5000, "", "sin(" * 60 + "q" + ")" * 60, "nan", "1e309"])


@st.composite
def values(draw):
    """A value of any type and shape the format can hold, often hostile."""
    shape = draw(st.sampled_from([(), (0,), (1,), (3,), (2, 2), (4, 4), (1, 1, 1), (2, 3, 3)]))
    kind = draw(st.sampled_from(["number", "array", "text", "texts", "group"]))
    if kind == "number":
        return draw(numbers)
    if kind == "text":
        return draw(texts)
    if kind == "texts":
        return draw(st.lists(texts, min_size=1, max_size=4))
    if kind == "group":
        return Group()
    fill = draw(numbers)
    dtype = bool if isinstance(fill, bool) else float
    return np.full(shape, fill, dtype=dtype)


def entries(group: Group):
    """(group, name, is_attr) of every attribute and child under ``group``."""
    for name in group.attrs:
        yield group, name, True
    for name, child in group.items.items():
        yield group, name, False
        if isinstance(child, Group):
            yield from entries(child)


#: One mutation: which entry (an index, modulo the tree's entries), what to do, and with what.
edits = st.tuples(st.integers(0, 10**6), st.sampled_from(["delete", "replace", "scale"]), values(),
                  st.sampled_from([0.0, -1.0, 1e300, np.nan, 1.0001]))


def mutated(name: str, changes) -> Group:
    """The golden tree ``name`` with ``changes`` (see :data:`edits`) applied in order."""
    root = golden_tree(name)
    for index, action, value, factor in changes:
        listed = [e for e in entries(root) if not (e[0] is root and e[1] == HASH_ATTR)]
        group, key, is_attr = listed[index % len(listed)]
        table = group.attrs if is_attr else group.items
        if action == "delete":
            del table[key]
        elif action == "replace":
            table[key] = 0.5 if is_attr and isinstance(value, Group) else value
        elif isinstance(table[key], np.ndarray) and table[key].dtype.kind == "f":
            table[key] = table[key] * factor
    return root


def outcome_of_cli(argv, capsys) -> int:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in out + err
    return code


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True,
          phases=[Phase.explicit, Phase.reuse, Phase.generate],   # an example costs ~1 s
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                 HealthCheck.data_too_large])
@given(name=st.sampled_from(sorted(TREES)), changes=st.lists(edits, min_size=1, max_size=3))
def test_fuzzed_artifacts_give_a_value_or_an_artifact_error(name, changes, capsys):
    folder = Path(tempfile.mkdtemp(prefix="synth-fuzz-"))
    try:
        try:
            path = rewritten(folder, mutated(name, changes))
        except ArtifactError:
            return                                      # the writer itself refuses the value
        TRIED["inputs"] += 1
        try:
            runtime.load(path)
        except ArtifactError as exc:
            assert "\n" not in str(exc)
        outcome_of_cli(["show", str(path)], capsys)
        outcome_of_cli(["verify", str(path)], capsys)
    finally:
        shutil.rmtree(folder)


def test_fuzz_tried_inputs():
    """Report how many mutated artifacts the fuzz test wrote and checked (run it with -s)."""
    print(f"\nfuzz: {TRIED['inputs']} mutated, re-hashed artifacts through load, show, verify")


# -- a build loads its own artifact back ---------------------------------------------------

def _lpv_spec(tmp_path, name: str, basis: list[str]) -> Path:
    from tests.unit.kind_spec_helpers import dump
    from tests.unit.test_lpv_kinds import SF_SPEC

    spec = tmp_path / f"{name}.yaml"
    spec.write_text(dump({**SF_SPEC, "name": name, "basis": basis}))
    return spec


def test_build_signs_with_the_key_file(tmp_path, capsys):
    key_file = tmp_path / "key"
    key_file.write_bytes(KEY)
    spec = _lpv_spec(tmp_path, "signed_sf", ["1", "cos(th)"])
    assert main(["build", str(spec), "-o", str(tmp_path / "out"), "--sign-key-file", str(key_file)]) == 0
    path = tmp_path / "out" / "signed_sf.h5"
    assert runtime.load(path, key=KEY) is not None
    assert "signature does not match" in refusal(path, key=b"other")


def test_build_fails_and_removes_an_artifact_the_runtime_refuses(tmp_path, capsys):
    deep = "sin(" * 45 + "th" + ")" * 45              # legal; its derivative is > 1000 characters
    spec = _lpv_spec(tmp_path, "deep_basis", ["1", deep])
    assert main(["build", str(spec), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "the runtime refuses the artifact" in err and "too long" in err
    assert not (tmp_path / "out" / "deep_basis.h5").exists()


def test_show_escapes_control_characters_of_artifact_strings(tmp_path, capsys):
    root = golden_tree("ch2_hinf")
    root.attrs["name"] = "\x1b[2J\x1b]0;owned\x07name"
    root.get("certificate").items["notes"] = ("\x1b[31mred\u202e", "line\nbreak")
    assert main(["show", str(rewritten(tmp_path, root))]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\u202e" not in out and "\x07" not in out
    assert "name \\x1b[2J\\x1b]0;owned\\x07name" in out and "note: line\\nbreak" in out


# -- the reader and the writer against h5py's high-level calls (issue 14) ------------------

def high_level_write(handle, group: Group) -> None:
    """The reference writer: h5py's high-level calls, as the writer made them before issue 14."""
    for name, value in group.attrs.items():
        value = reader.normalize(value)
        handle.attrs[name] = list(value) if isinstance(value, tuple) else value
    for name, child in group.items.items():
        if isinstance(child, Group):
            high_level_write(handle.create_group(name), child)
            continue
        value = reader.normalize(child)
        if isinstance(value, (str, tuple)):
            handle.create_dataset(name, data=value if isinstance(value, str) else list(value),
                                  dtype=h5py.string_dtype("utf-8"))
        else:
            handle.create_dataset(name, data=np.asarray(value))


def high_level_read(node) -> Group:
    """The reference reader: ``attrs[name]``, ``dataset.asstr()[()]`` and ``dataset[()]``."""
    def value(raw):
        return reader.normalize(raw.decode("utf-8") if isinstance(raw, bytes) else raw)
    group = Group({name: value(node.attrs[name]) for name in node.attrs})
    for name in node:
        child = node[name]
        if isinstance(child, h5py.Group):
            group.items[name] = high_level_read(child)
        else:
            group.items[name] = value(child.asstr()[()] if h5py.check_string_dtype(child.dtype)
                                      else child[()])
    return group


def assert_same_tree(a, b, where: str = "/") -> None:
    """Equal trees: the same names in the same order, value types, dtypes, shapes and values."""
    assert isinstance(a, Group) == isinstance(b, Group), where
    if isinstance(a, Group):
        assert list(a.attrs) == list(b.attrs) and list(a.items) == list(b.items), where
        for name in a.attrs:
            assert_same_tree(a.attrs[name], b.attrs[name], f"{where} attr {name}")
        for name in a.items:
            assert_same_tree(a.items[name], b.items[name], f"{where.rstrip('/')}/{name}")
        return
    assert type(a) is type(b), (where, type(a), type(b))
    if isinstance(a, (str, tuple)):
        assert a == b, where
    else:
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where


def every_value_tree() -> Group:
    """Every value type the writer takes, non-ASCII and nested names, empty arrays."""
    root = Group({"a_float": 0.25, "an_int": np.int32(-3), "a_bool": True, "text": "γ",
                  "names": ["x", "ẋ"], "flags": np.array([True, False]), "ünï": np.zeros((0, 2))})
    root.items["spec"] = "kind: x\n"
    root.items["γ"] = Group({"ä": "ü"}, {"δ": np.arange(6.0).reshape(2, 3), "k": np.arange(3),
                                        "mask": np.array([[True]]), "basis": ("1", "sin(q)"),
                                        "scalar": 1.5, "flag": np.bool_(False), "none": np.zeros(0)})
    root.items["a/b"] = Group({"x": 1}, {"c/d": 2.0})      # h5py makes the intermediate groups
    return root


@pytest.mark.parametrize("name", [None, "mjls_of_two_mode", "ch8_fdi"])
def test_writer_makes_the_file_of_h5pys_high_level_calls_byte_for_byte(tmp_path, name):
    root = every_value_tree() if name is None else golden_tree(name)
    files = []
    for label, write in (("now", _write_group), ("reference", high_level_write)):
        files.append(tmp_path / f"{label}.h5")
        with h5py.File(files[-1], "w", track_order=False, locking=False) as handle:
            write(handle, root)
    assert files[0].read_bytes() == files[1].read_bytes()


def foreign_file(path: Path) -> Path:
    """What another tool may write and the reader accepts: other widths, byte orders, ASCII and
    fixed-length strings beside UTF-8 ones, chunked and compressed storage, tracked attribute
    order, and attributes on datasets (not part of the tree)."""
    with h5py.File(path, "w") as f:
        f.attrs.update({"i32": np.int32(3), "u8": np.arange(3, dtype=np.uint8), "f32": np.float32(1.5),
                        "fixed": np.bytes_(b"fix"), "fixed_list": np.array([b"a", b"bc"]),
                        "utf8": ["x", "ÿ"], "bools": np.array([True, False]), "zero": np.zeros((0, 2))})
        f.attrs["ascii"] = np.array(b"abc", dtype=h5py.string_dtype("ascii"))
        f["f32"], f["big_endian"] = np.ones(3, dtype=np.float32), np.arange(3, dtype=">f8")
        f["i16"], f["bool"], f["empty"] = np.int16(7), np.bool_(True), np.zeros((0,))
        f.create_dataset("ascii", data=b"xyz", dtype=h5py.string_dtype("ascii"))
        f.create_dataset("utf8", data=["a", "β"], dtype=h5py.string_dtype())
        f["fixed"], f["fixed_one"] = np.array([b"ab", b"c"]), np.bytes_(b"one")
        f.create_dataset("chunked", data=np.arange(100.0), chunks=(10,), compression="gzip")
        f["chunked"].attrs["unit"] = "m"
        tracked = f.create_group("tracked", track_order=True)
        for name in ("z", "a", "m"):
            tracked.attrs[name] = 1.0
    return path


@pytest.mark.parametrize("name", [None, "mjls_of_two_mode", "ch8_fdi"])
def test_reader_gives_the_tree_of_h5pys_high_level_calls(tmp_path, name):
    path = foreign_file(tmp_path / "foreign.h5") if name is None else ROOT / "artifacts" / f"{name}.h5"
    with h5py.File(path, "r") as handle:
        expected = high_level_read(handle)
    got = reader._read_file(path)
    assert_same_tree(got, expected)
    if name is None:                                  # what the reference's calls give
        assert list(got.get("tracked").attrs) == ["z", "a", "m"]
        assert got.attrs["ascii"] == "abc" and got.items["utf8"] == ("a", "β")


def test_reader_closes_what_it_opened(tmp_path):
    path = rewritten(tmp_path, golden_tree("mjls_of_two_mode"))
    read_artifact(path)
    with h5py.File(path, "r+") as handle:             # refused while a read-only handle is open
        handle.attrs["x"] = 1.0


def _named_datatype(f):
    f["t"] = np.dtype("f8")


def _empty_attribute(f):
    f.attrs["e"] = h5py.Empty("f8")


def _empty_dataset(f):
    f.create_dataset("d", data=h5py.Empty("f8"))


def _empty_string_dataset(f):                        # the high-level read raised AttributeError
    f.create_dataset("d", data=h5py.Empty(h5py.string_dtype()))


def _second_link_to_a_dataset(f):
    f["x"] = np.zeros(3)
    f["y"] = f["x"]


def _compound_attribute_of_a_dataset(f):
    f["g"] = np.zeros(2)
    f["g"].attrs["c"] = np.zeros(2, dtype=[("a", "f8"), ("b", "i4")])


def _nested_too_deeply(f):
    group = f
    for depth in range(14):
        group = group.create_group(f"l{depth}")


def _not_ascii(f):
    f.create_dataset("s", data=np.array([b"\xff"], dtype=h5py.string_dtype("ascii")))


def _attribute_string_not_utf8(f):                   # the content hash raised UnicodeEncodeError
    f.attrs["s"] = np.array(b"\xff", dtype=h5py.string_dtype("ascii"))


def _attribute_name_not_utf8(f):                     # the high-level read's tree failed to sort
    space = h5py.h5s.create_simple(())
    h5py.h5a.create(f.id, b"\xff", h5py.h5t.py_create(np.dtype("f8")), space).write(np.array(1.0))


@pytest.mark.parametrize("attack, reason", [
    (_named_datatype, "'/t' is neither a group nor a dataset"),
    (_empty_attribute, "attribute 'e': unsupported value type object"),
    (_empty_dataset, "dataset '/d': unsupported value type object"),
    (_empty_string_dataset, "dataset '/d': unsupported value type object"),
    (_second_link_to_a_dataset, "'/x' is a second link to an object already read"),
    (_compound_attribute_of_a_dataset, "attribute 'c' of '/g': unsupported value type [('a', '<f8')"),
    (_nested_too_deeply, "'/l0/l1/l2/l3/l4/l5/l6/l7/l8/l9/l10/l11/l12': groups nested too deeply"),
    (_not_ascii, "not a readable HDF5 file (truncated or corrupt?): 'ascii' codec can't decode"),
    (_attribute_string_not_utf8, "not a readable HDF5 file (truncated or corrupt?): 'utf-8' codec can't decode"),
    (_attribute_name_not_utf8, "not a readable HDF5 file (truncated or corrupt?): 'utf-8' codec can't decode"),
], ids=lambda v: v.__name__.lstrip("_") if callable(v) else "")
def test_reader_refuses_foreign_objects_in_one_line(tmp_path, attack, reason):
    path = tmp_path / "attack.h5"
    with base_file(path) as f:
        attack(f)
    assert reason in refusal(path)
