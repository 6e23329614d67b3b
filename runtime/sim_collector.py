"""Python's cyclic garbage collector held off for a stretch of work that makes no cycles.

A run of ``runtime.sim.run`` allocates a few lists and tuples of floats per step (the state,
the stage slopes, the logged rows), tens of thousands per run; importing numpy, scipy and
h5py allocates hundreds of thousands of objects.  Every 700 allocations of containers start
a young collection, every tenth of those an older one, and whenever the objects that
survived them reach a quarter of those already old, a full collection traverses every object
the process holds.  In a process that has imported the toolbox those full collections were
about a fifth of a 5 s run's time, and during the imports of a Chapter 2 build about 40–90 ms
of it (docs/performance.md).  Neither a run nor an import makes reference cycles of its own,
so reference counting frees what they discard as before; a cycle made meanwhile (by a law,
say) is collected once the collector is back on.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager


@contextmanager
def collector_paused():
    """The collector off for the duration (as ``timeit`` does while it times), and switched
    back on after only if it was on before, also when the body raises.

    The switch is the interpreter's, not the thread's: of runs in several threads, the one
    that found the collector on switches it back on when it ends (the others then finish with
    it on, which costs them time, not results)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
