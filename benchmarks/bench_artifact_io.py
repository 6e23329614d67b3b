"""Benchmark: reading and writing every golden artifact, this tree against a baseline tree.

The baseline (e.g. ``git -C /work/main archive 866b92c | tar -x -C /tmp/base_reader``) is
imported by path in the same process: its ``runtime/artifact.py`` as the baseline reader and
its ``synth/artifact.py`` as the baseline writer (which takes the tree type, the content hash
and ``normalize`` of this tree's ``runtime.artifact``: the same bytes hashed, but the hash now
feeds the arrays without a copy, so the baseline's write figure is a little lower than the
baseline tree's own).  For
each golden in ``artifacts/`` it prints the CPU time (``time.process_time``, best of
``--repeats``, the two readers and the two writers alternating) of

- a read: ``read_artifact`` (structure walk, values, content hash, root checks);
- a write: ``write_artifact`` of the tree read (hash, HDF5 file, fsync, rename);

and checks that both readers give equal trees (every group, attribute and dataset: type,
dtype, shape and value, NaN equal to NaN) and that both writers give the same file: equal
content hash, equal trees read back, and whether the two files are identical byte for byte.

With ``--stripped`` the files timed are the goldens as ``tests/unit/test_layout.py`` strips
them before tampering (no simulation, a one-flag certificate).  With ``--suite`` it also runs
``tests/unit/test_layout.py`` and ``tests/unit/test_artifact_trust.py`` in both trees
(``pytest -n 0``, ``SYNTH_TEST_TIMES``) and prints the CPU seconds the tests report, summed
per module, and in this tree also over the baseline's tests only.

Usage:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_artifact_io.py --baseline DIR
        [--repeats 5] [--only ch8_fdi ...] [--stripped] [--suite [--no-table]]
"""

from __future__ import annotations

import argparse
import filecmp
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import runtime.artifact as reader  # noqa: E402  (this tree, after the path above)
import synth.artifact as writer  # noqa: E402

SUITE = ("tests/unit/test_layout.py", "tests/unit/test_artifact_trust.py")


def load_by_path(name: str, path: Path):
    """The module at ``path`` under the name ``name`` (its own imports resolve in this tree)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module                  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def same_tree(a, b, where: str = "/") -> None:
    """Raise AssertionError naming the first place where two read trees differ."""
    assert type(a).__name__ == type(b).__name__, where
    if type(a).__name__ == "Group":
        assert list(a.attrs) == list(b.attrs), (where, list(a.attrs), list(b.attrs))
        assert list(a.items) == list(b.items), (where, list(a.items), list(b.items))
        for name in a.attrs:
            same_value(a.attrs[name], b.attrs[name], f"{where} attr {name}")
        for name in a.items:
            same_tree(a.items[name], b.items[name], f"{where.rstrip('/')}/{name}")
    else:
        same_value(a, b, where)


def same_value(a, b, where: str) -> None:
    assert type(a) is type(b), (where, type(a), type(b))
    if isinstance(a, (str, tuple)):
        assert a == b, where
        return
    assert a.dtype == b.dtype and a.shape == b.shape, (where, a.dtype, b.dtype, a.shape, b.shape)
    assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return min(times)


def stripped(root):
    """``root`` without its simulation and with a one-flag certificate: the start of
    ``tests/unit/test_layout.py``'s tampered files."""
    items = {k: v for k, v in root.items.items() if k != "simulation"}
    items["certificate"] = reader.Group({"passed": root.attrs["verified"]})
    return reader.Group(dict(root.attrs), items)


def io_table(base_reader, base_writer, goldens, repeats: int, strip: bool) -> None:
    print("| artifact | entries | read baseline ms | read now ms | ratio | write baseline ms | "
          "write now ms | ratio | same bytes |\n|---|---|---|---|---|---|---|---|---|")
    totals = np.zeros(4)
    with tempfile.TemporaryDirectory(prefix="bench-artifact-io-") as folder:
        for path in goldens:
            if strip:
                source = Path(folder) / f"{path.stem}.stripped.h5"
                writer.write_artifact(source, stripped(reader.read_artifact(path).root))
                path = source
            now_tree = reader.read_artifact(path, allow_unverified=True).root
            same_tree(base_reader.read_artifact(path, allow_unverified=True).root, now_tree)
            out = {"baseline": Path(folder) / f"{path.stem}.base.h5", "now": Path(folder) / f"{path.stem}.now.h5"}
            digests = {"baseline": base_writer.write_artifact(out["baseline"], now_tree),
                       "now": writer.write_artifact(out["now"], now_tree)}
            assert digests["baseline"] == digests["now"] == now_tree.attrs[reader.HASH_ATTR], path
            same_tree(reader.read_artifact(out["baseline"], allow_unverified=True).root,
                      reader.read_artifact(out["now"], allow_unverified=True).root)
            identical = filecmp.cmp(out["baseline"], out["now"], shallow=False)
            times = []
            for read in (base_reader.read_artifact, reader.read_artifact):
                times.append(best_of(lambda: read(path, allow_unverified=True), repeats))
            for write in (base_writer.write_artifact, writer.write_artifact):
                times.append(best_of(lambda: write(out["now"], now_tree), repeats))
            times = np.array(times) * 1e3
            totals += times
            print(f"| {path.stem.removesuffix('.stripped')} | {count(now_tree)} | {times[0]:.1f} | {times[1]:.1f} | "
                  f"{times[0] / times[1]:.2f} | {times[2]:.1f} | {times[3]:.1f} | "
                  f"{times[2] / times[3]:.2f} | {'yes' if identical else 'no'} |")
    print(f"| all {len(goldens)} | | {totals[0]:.0f} | {totals[1]:.0f} | {totals[0] / totals[1]:.2f} | "
          f"{totals[2]:.0f} | {totals[3]:.0f} | {totals[2] / totals[3]:.2f} | |")


def count(group) -> int:
    """Groups, datasets and attributes of a tree (the entries of the table)."""
    return len(group.attrs) + sum(1 + (count(c) if type(c).__name__ == "Group" else 0)
                                  for c in group.items.values())


def suite_cpu(tree: Path) -> dict[str, float]:
    """CPU seconds of each test of :data:`SUITE` run in ``tree`` (``pytest -n 0``), by node id."""
    with tempfile.NamedTemporaryFile(suffix=".tsv", delete=False) as handle:
        times = Path(handle.name)
    env = {**os.environ, "PYTHONPATH": str(tree), "SYNTH_TEST_TIMES": str(times),
           "OPENBLAS_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-m", "pytest", "-n", "0", "-q", "-p", "no:cacheprovider", *SUITE],
                   cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
    cpu = {}
    for line in times.read_text().splitlines():
        seconds, _wall, node = line.split("\t")[:3]
        cpu[node] = float(seconds)
    times.unlink()
    return cpu


def suite_table(base: Path) -> None:
    """The CPU of :data:`SUITE` per module in both trees, and in this tree over the baseline's
    tests only (tests added since are the difference)."""
    before, after = suite_cpu(base), suite_cpu(ROOT)
    print("\n| test module | baseline CPU s (tests) | now CPU s (tests) | now, the baseline's tests |\n"
          "|---|---|---|---|")
    for module in SUITE:
        old = {n: t for n, t in before.items() if n.startswith(module + "::")}
        new = {n: t for n, t in after.items() if n.startswith(module + "::")}
        common = sum(t for n, t in new.items() if n in old)
        print(f"| {module} | {sum(old.values()):.1f} ({len(old)}) | {sum(new.values()):.1f} ({len(new)}) | "
              f"{common:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--baseline", type=Path, required=True)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", nargs="+", default=None, help="artifact names (stems)")
    parser.add_argument("--stripped", action="store_true",
                        help="time the goldens as test_layout's tampering tests write them")
    parser.add_argument("--suite", action="store_true")
    parser.add_argument("--no-table", action="store_true", help="only the suite's CPU (with --suite)")
    args = parser.parse_args()
    base = args.baseline.resolve()
    base_reader = load_by_path("baseline_runtime_artifact", base / "runtime" / "artifact.py")
    base_writer = load_by_path("baseline_synth_artifact", base / "synth" / "artifact.py")
    goldens = sorted((ROOT / "artifacts").glob("*.h5"))
    if args.only:
        goldens = [p for p in goldens if p.stem in args.only]
    print(f"load average {os.getloadavg()[0]:.1f}; CPU ms, best of {args.repeats}")
    if not args.no_table:
        io_table(base_reader, base_writer, goldens, args.repeats, args.stripped)
    if args.suite:
        suite_table(base)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
