"""CPU seconds of ``synth.plot.plot_artifact`` on every golden artifact, this tree's plotting
modules against a baseline tree's in the same process (alternated per artifact), and of the
plot test modules run by pytest (``-n 0``) in each tree.

The two trees' ``synth/plot*.py`` are loaded side by side: each is put in ``sys.modules`` while
its ``plot_artifact`` runs, everything else (runtime, kinds, matplotlib) is shared.  Each PNG's
pixel size is compared between the two trees; ``--check`` also asks
``synth.plot_layout.text_overlaps`` whether this tree's fixed margins clipped a text of any
figure (docs/performance.md, "Issue 14, the figures").

Usage:  git -C /work/main archive 866b92c | tar -x -C /tmp/base_plots
        OPENBLAS_NUM_THREADS=1 python benchmarks/bench_plots.py --baseline /tmp/base_plots
        [--rounds 2] [--check] [--suite [--suite-rounds 2]] [names of goldens]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import resource
import struct
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import runtime
import synth

HERE = Path(__file__).resolve().parents[1]
#: The plotting modules swapped between the trees (those a tree lacks are left out of it).
MODULES = ("synth.plot_layout", "synth.plot_explicit", "synth.plot_fdi", "synth.plot")
#: The test modules of the figures (``--suite``).
TEST_MODULES = ("tests/unit/test_plots.py", "tests/unit/test_plot_fdi.py",
                "tests/unit/test_plot_cooperative.py")


def load_tree(root: Path) -> dict:
    """The plotting modules of the tree at ``root``, imported under their own names without
    staying in ``sys.modules``."""
    saved = {name: sys.modules.pop(name) for name in MODULES if name in sys.modules}
    modules = {}
    try:
        for name in MODULES:
            source = root / (name.replace(".", "/") + ".py")
            if not source.exists():
                continue
            spec = importlib.util.spec_from_file_location(name, source)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
            modules[name] = module
    finally:
        for name in MODULES:
            sys.modules.pop(name, None)
        sys.modules.update(saved)
    return modules


@contextmanager
def installed(modules: dict):
    """``modules`` (``load_tree``) in ``sys.modules`` and on the ``synth`` package meanwhile."""
    saved = {name: sys.modules.pop(name) for name in MODULES if name in sys.modules}
    sys.modules.update(modules)
    attrs = {name: getattr(synth, name.split(".")[1], None) for name in MODULES}
    for name, module in modules.items():
        setattr(synth, name.split(".")[1], module)
    try:
        yield modules["synth.plot"]
    finally:
        for name in MODULES:
            sys.modules.pop(name, None)
            if attrs[name] is None:
                synth.__dict__.pop(name.split(".")[1], None)
            else:
                setattr(synth, name.split(".")[1], attrs[name])
        sys.modules.update(saved)


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR chunk."""
    head = path.read_bytes()[:24]
    return struct.unpack(">II", head[16:24])


@dataclass
class Timing:
    """CPU seconds of one tree's ``plot_artifact`` per round, and the files of its last round."""

    cpu: list = field(default_factory=list)
    files: list = field(default_factory=list)


def plot_once(modules: dict, artifact, out: Path, check: bool) -> tuple[float, list, list]:
    """CPU s of ``plot_artifact(artifact, out)`` with ``modules`` installed, the files written
    and, with ``check``, the clipped texts ``text_overlaps`` finds (checked after the timing)."""
    with installed(modules) as plot:
        figures = []
        layout = modules.get("synth.plot_layout")
        if check and layout is not None:
            saving = layout.save
            keep = (lambda fig, path: (figures.append((Path(path).name, fig)), saving(fig, path))[1])
            plot.save, layout.save = keep, keep
        try:
            cpu = time.process_time()
            files = plot.plot_artifact(artifact, out)
            cpu = time.process_time() - cpu
        finally:
            if check and layout is not None:
                plot.save, layout.save = saving, saving
        clipped = [f"{name}: {what}" for name, fig in figures for what in layout.text_overlaps(fig)]
    return cpu, files, clipped


def bench_goldens(base: dict, now: dict, names: list, rounds: int, check: bool) -> None:
    """The per-artifact table (CPU s, best of ``rounds``; which tree goes first alternates
    between rounds and between artifacts)."""
    print("| artifact | PNGs | baseline CPU s | now CPU s | ratio | pixel sizes equal |")
    print("|---|---|---|---|---|---|")
    totals, problems = np.zeros(2), []
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(names):
            artifact = runtime.read_artifact(HERE / "artifacts" / f"{name}.h5", allow_unverified=True)
            timings = {"base": Timing(), "now": Timing()}
            for r in range(rounds):
                order = ("base", "now") if (r + i) % 2 == 0 else ("now", "base")
                for tree in order:
                    out = Path(tmp) / tree / name / str(r)
                    cpu, files, clipped = plot_once(base if tree == "base" else now, artifact, out,
                                                    check and tree == "now" and r == 0)
                    timings[tree].cpu.append(cpu)
                    timings[tree].files = files
                    problems += clipped
            b, n = (min(timings[k].cpu) for k in ("base", "now"))
            totals += (b, n)
            same = [p.name for p in timings["base"].files] == [p.name for p in timings["now"].files] and all(
                png_size(p) == png_size(q) for p, q in zip(timings["base"].files, timings["now"].files))
            print(f"| {name} | {len(timings['now'].files)} | {b:.2f} | {n:.2f} | "
                  f"{b / n if n else float('nan'):.2f} | {'yes' if same else 'NO'} |", flush=True)
    print(f"| all {len(names)} | | {totals[0]:.2f} | {totals[1]:.2f} | {totals[0] / totals[1]:.2f} | |")
    if check:
        print(f"\ntext_overlaps: {len(problems)} clipped texts" + "".join(f"\n  {p}" for p in problems))


def suite_cpu(root: Path) -> tuple[float, str]:
    """CPU s (user + system of the child) of the plot test modules run by pytest in ``root``
    (``-n 0``; the project's ``-q`` leaves pytest's summary line), and that line."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-m", "pytest", "-n", "0", "-p", "no:cacheprovider",
                           *TEST_MODULES], cwd=root, env=env, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, done.stdout.strip().splitlines()[-1].strip("= ")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="golden artifact names (default: all)")
    parser.add_argument("--baseline", type=Path, default=Path("/tmp/base_plots"))
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--check", action="store_true", help="look for clipped texts")
    parser.add_argument("--suite", action="store_true", help="also time the plot test modules")
    parser.add_argument("--suite-rounds", type=int, default=2, help="runs of each tree's tests")
    parser.add_argument("--no-goldens", action="store_true", help="only the test modules")
    args = parser.parse_args()
    names = args.names or sorted(p.stem for p in (HERE / "artifacts").glob("*.h5"))
    if not args.no_goldens:
        base, now = load_tree(args.baseline), load_tree(HERE)
        warm = runtime.read_artifact(HERE / "artifacts" / "ch2_hinf.h5", allow_unverified=True)
        with tempfile.TemporaryDirectory() as tmp:          # imports and font caches of both trees
            plot_once(base, warm, Path(tmp) / "b", False)
            plot_once(now, warm, Path(tmp) / "n", False)
        bench_goldens(base, now, names, args.rounds, args.check)
    if args.suite or args.no_goldens:
        print("\n| tree | CPU s | pytest |\n|---|---|---|")
        trees = (("baseline", args.baseline), ("now", HERE))
        for r in range(args.suite_rounds):
            for label, root in trees if r % 2 == 0 else trees[::-1]:
                cpu, last = suite_cpu(root)
                print(f"| {label} | {cpu:.1f} | {last} |", flush=True)


if __name__ == "__main__":
    main()
