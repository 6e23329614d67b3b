"""Summary of a test timing file written with ``SYNTH_TEST_TIMES=<file> pytest``
(``tests/conftest.py``: CPU s, wall s, node id, and in newer files the xdist worker and the
end time of each test).

Prints the CPU and wall sums per test module (largest first), per worker (with how long the
last worker ran alone after the others had finished), and with ``--order`` (the node ids of
``pytest --collect-only``, one per line, in collection order) what xdist's ``worksteal``
scheduler would make of these durations on two workers: the initial halves, stealing half
of the longer queue's tail when a worker has fewer than two tests queued (the rule of
``xdist.scheduler.worksteal``), the message latency ignored.

Usage:  python benchmarks/suite_times.py /tmp/times.tsv [--top 20] [--order collected.txt]
"""

from __future__ import annotations

import argparse
import heapq
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

#: A worker asks for more work when fewer than this many of its tests are queued (xdist 3.x).
MIN_PENDING = 2


@dataclass(frozen=True)
class Timing:
    """One line of the timing file."""

    cpu: float
    wall: float
    node: str
    worker: str | None
    end: float | None


def read_times(path: Path) -> list[Timing]:
    """The lines of a timing file (three or five tab-separated columns)."""
    rows = []
    for line in path.read_text().splitlines():
        cells = line.split("\t")
        worker, end = (cells[3], float(cells[4])) if len(cells) >= 5 else (None, None)
        rows.append(Timing(float(cells[0]), float(cells[1]), cells[2], worker, end))
    return rows


def worksteal_ends(order: list[str], seconds: dict[str, float], workers: int = 2) -> list[float]:
    """When each of ``workers`` would finish ``order`` under worksteal, tests missing from
    ``seconds`` counted as 0 s."""
    queues, start = [], 0
    for w in range(workers):
        size = (len(order) - start) // (workers - w)
        queues.append(list(range(start, start + size)))
        start += size
    events = [(seconds.get(order[q[0]], 0.0), w) for w, q in enumerate(queues) if q]
    heapq.heapify(events)
    ends = [0.0] * workers
    while events:
        now, w = heapq.heappop(events)
        queues[w].pop(0)
        ends[w] = now
        if len(queues[w]) < MIN_PENDING:
            donor = max((o for o in range(workers) if o != w), key=lambda o: len(queues[o]))
            count = min(len(queues[donor]) // 2, max(0, len(queues[donor]) - MIN_PENDING))
            if count:
                queues[w] += queues[donor][-count:]
                del queues[donor][-count:]
        if queues[w]:
            heapq.heappush(events, (now + seconds.get(order[queues[w][0]], 0.0), w))
    return ends


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("times", type=Path)
    parser.add_argument("--top", type=int, default=20, help="modules to list")
    parser.add_argument("--order", type=Path, help="collected node ids, in collection order")
    args = parser.parse_args()
    rows = read_times(args.times)
    modules: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for row in rows:
        entry = modules[row.node.split("::")[0]]
        entry[0] += row.cpu
        entry[1] += row.wall
        entry[2] += 1
    print(f"{len(rows)} tests: CPU {sum(r.cpu for r in rows):.1f} s, wall {sum(r.wall for r in rows):.1f} s")
    print("| module | tests | CPU s | wall s |\n|---|---|---|---|")
    for name, (cpu, wall, count) in sorted(modules.items(), key=lambda kv: -kv[1][1])[:args.top]:
        print(f"| {name} | {count} | {cpu:.1f} | {wall:.1f} |")
    by_worker = defaultdict(list)
    for row in rows:
        if row.worker is not None:
            by_worker[row.worker].append(row)
    if by_worker:
        first = min(r.end - r.wall for r in rows if r.end is not None)
        ends = {w: max(r.end for r in rs) - first for w, rs in by_worker.items()}
        for w, rs in sorted(by_worker.items()):
            print(f"worker {w}: {len(rs)} tests, CPU {sum(r.cpu for r in rs):.1f} s, "
                  f"wall {sum(r.wall for r in rs):.1f} s, last test ended at {ends[w]:.1f} s")
        print(f"the last worker ran alone for {max(ends.values()) - min(ends.values()):.1f} s")
    if args.order:
        order = [line.strip() for line in args.order.read_text().splitlines() if "::" in line]
        for column in ("wall", "cpu"):
            seconds = {r.node: getattr(r, column) for r in rows}
            ends = worksteal_ends(order, seconds)
            print(f"worksteal on 2 workers, {column} durations: ends at "
                  + ", ".join(f"{e:.1f}" for e in ends) + " s")


if __name__ == "__main__":
    main()
