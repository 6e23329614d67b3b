"""Artifact layouts: the mechanism on a toy tree, the docs rendered from the declarations, and
every golden artifact with each declared entry deleted or mis-shaped refused with its path."""

import copy
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import runtime
from runtime.artifact import Artifact, Group, read_artifact
from runtime.errors import ArtifactError
from runtime.layout import AttrIs, Entry, Layout, Part, Present
from runtime.layouts import LAYOUTS
from synth.artifact import write_artifact
from synth.cli import main
from synth.kinds import KINDS
from synth.layout_docs import DOC, documented_kinds, rendered

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = sorted((ROOT / "artifacts").glob("*.h5"))

TOY = Layout("toy", (
    Part((Entry("problem", "int64", (), attr="size", defines="k"),
          Entry("problem/A", "float64", ("n", "n")),
          Entry("problem/B", "float64", ("n", "k")),
          Entry("problem/T", "float64", ("2*n",)),
          Entry("problem/names", "str", ("k",)),
          Entry("problem", "str", (), attr="mode"))),
    Part((Entry("problem/extra/x", "float64", (), bound="> 0"),), Present("problem/extra")),
    Part((Entry("problem", "float64", (), attr="margin"),), AttrIs("problem", "mode", "min"))))


def toy_root(**changes) -> Group:
    problem = Group({"size": 2, "mode": "given"},
                    {"A": np.eye(3), "B": np.ones((3, 2)), "T": np.zeros(6), "names": ("a", "b")})
    problem.items.update(changes)
    return Group({}, {"problem": problem})


def test_check_resolves_symbolic_dimensions():
    assert TOY.check(toy_root()) == {"k": 2, "n": 3}


@pytest.mark.parametrize("root, match", [
    (toy_root(A=np.eye(4)), r"'/problem/B' has shape \(3, 2\), expected \(n, k\) with k = 2 "
                            r"from '/problem attr size', n = 4 from '/problem/A'"),
    (toy_root(T=np.zeros(5)), r"'/problem/T' has shape \(5,\), expected \(2\*n,\) with n = 3"),
    (toy_root(names=("a",)), r"'/problem/names' has shape \(1,\), expected \(k,\)"),
    (toy_root(B=np.ones(3)), r"'/problem/B' has shape \(3,\), expected \(n, k\)"),
    (toy_root(A=np.eye(3, dtype=int)), "'/problem/A' is int64, expected float64"),
    (toy_root(A=np.full((3, 3), np.nan)), "'/problem/A' has non-finite entries"),
    (toy_root(C=np.eye(3)), "'/problem/C' is not part of the toy artifact layout"),
    (toy_root(extra=Group()), "artifact has no '/problem/extra/x'"),
    (toy_root(extra=Group({}, {"x": -1.0})), r"'/problem/extra/x' = -1.0 must be > 0"),
])
def test_check_refuses_naming_the_path(root, match):
    with pytest.raises(ArtifactError, match=match):
        TOY.check(root)


def test_conditional_part_follows_its_attribute():
    root = toy_root()
    root.items["problem"].attrs["mode"] = "min"
    with pytest.raises(ArtifactError, match="'/problem' has no attribute 'margin'"):
        TOY.check(root)
    root.items["problem"].attrs["margin"] = 0.5
    TOY.check(root)


def test_accessors_are_typed_and_refuse_undeclared_paths():
    artifact = Artifact("toy.h5", toy_root())
    assert TOY.attr(artifact, "problem", "size") == 2 and isinstance(TOY.attr(artifact, "problem", "size"), int)
    assert TOY.strings(artifact, "problem/names") == ("a", "b")
    np.testing.assert_array_equal(TOY.array(artifact, "problem/A"), np.eye(3))
    with pytest.raises(LookupError, match="not declared in the toy layout"):
        TOY.array(artifact, "problem/C")


def test_docs_hold_exactly_the_rendered_tables():
    text = DOC.read_text()
    assert sorted(documented_kinds(text)) == sorted(LAYOUTS)
    assert text == rendered(text), "run python -m synth.layout_docs"


#: Each golden as :func:`stripped` left it, once a test of this module has read it.
STRIPPED: dict[Path, Group] = {}


def stripped(path: Path, root: Group) -> Group:
    """``root`` (read from ``path``) without its simulation and with a one-flag certificate, the
    tampering tests' starting point (smaller files; neither is read before a layout check
    fails), kept in :data:`STRIPPED`; ``root``'s children are shared, not copied."""
    items = {k: v for k, v in root.items.items() if k != "simulation"}
    items["certificate"] = Group({"passed": root.attrs["verified"]})
    STRIPPED[path] = Group(dict(root.attrs), items)
    return STRIPPED[path]


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_golden_artifacts_match_their_layouts(path):
    artifact = read_artifact(path)
    LAYOUTS[artifact.kind].check(artifact.root)
    stripped(path, artifact.root)


# ---------------------------------------------------------------------------- tampering

def _present_entries(layout: Layout, root: Group):
    return [e for part in layout.parts if part.when is None or part.when.holds(root)
            for e in part.entries]


def _misshaped(value):
    """``value`` with one axis too many (a string list becomes one string, a string a list)."""
    if isinstance(value, str):
        return (value, value)
    if isinstance(value, tuple):
        return value[0]
    return np.asarray(value)[..., None]


def _tampered(root: Group, entry: Entry, how: str) -> Group:
    copy_ = copy.deepcopy(root)
    group_path, _, name = entry.path.rpartition("/") if entry.attr is None else (entry.path, "", entry.attr)
    holder = copy_.get(group_path) if group_path else copy_
    table = holder.items if entry.attr is None else holder.attrs
    if how == "deleted":
        del table[name]
    else:
        table[name] = _misshaped(table[name])
    return copy_


def _goldens_by_kind() -> dict[str, list[Path]]:
    by_kind: dict[str, list[Path]] = {}
    for path in GOLDEN:
        with h5py.File(path, "r") as f:
            by_kind.setdefault(str(f.attrs["kind"]), []).append(path)
    return by_kind


GOLDEN_BY_KIND = _goldens_by_kind()


@pytest.mark.parametrize("kind_name", sorted(GOLDEN_BY_KIND))
def test_every_declared_entry_deleted_or_misshaped_is_refused_naming_it(kind_name, tmp_path, capsys):
    """Each tampered copy, re-hashed and written with the project's writer: the runtime law
    (``runtime.load`` after reading) and the kind's ``load`` raise ArtifactError naming the
    entry, and ``synth verify`` of the file exits 2 with one line naming it.

    Every entry of the kind's layout present in any of its goldens is tampered once, in the
    first golden (by name) that holds it: the same entry of another golden of the kind goes
    through the same reader, so repeating it would only cost time (optional parts, such as a
    nominal stage or a reconfiguration plan, are present in some goldens only)."""
    kind = KINDS[kind_name]
    done = set()
    for path in GOLDEN_BY_KIND[kind_name]:
        golden = STRIPPED[path] if path in STRIPPED else stripped(path, read_artifact(path).root)
        entries = [e for e in _present_entries(kind.layout, golden) if e.where not in done]
        done.update(e.where for e in entries)
        _refused_when_tampered(kind, golden, entries, tmp_path / path.stem, capsys)


def _refused_when_tampered(kind, golden: Group, entries, tmp_path: Path, capsys) -> None:
    tmp_path.mkdir()
    for number, entry in enumerate(entries):
        for how in ("deleted", "misshaped"):
            out = tmp_path / f"{number}_{how}.h5"
            tampered = _tampered(golden, entry, how)
            write_artifact(out, tampered)
            read = Artifact(str(out), tampered)       # what read_artifact(out) gives: the CLI
            what = f"{entry.where} {how}"             # reads the file, the others reuse it
            with pytest.raises(ArtifactError) as info:
                runtime.controller_from_artifact(read)
            assert f"/{entry.path}" in str(info.value) and (entry.attr or "") in str(info.value), what
            with pytest.raises(ArtifactError, match=f"/{entry.path}"):
                kind.load(read)
            assert main(["verify", str(out)]) == 2, what
            err = capsys.readouterr().err.strip()
            assert err.count("\n") == 0 and f"/{entry.path}" in err, (what, err)


def test_cli_verify_of_an_artifact_without_nmeas_exits_2_without_traceback(tmp_path):
    root = read_artifact(ROOT / "artifacts" / "ch2_hinf.h5").root
    del root.get("problem/P").attrs["nmeas"]
    out = tmp_path / "no_nmeas.h5"
    write_artifact(out, root)
    done = subprocess.run([sys.executable, "-m", "synth.cli", "verify", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: {out}: '/problem/P' has no attribute 'nmeas'"
