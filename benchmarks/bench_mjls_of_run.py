"""Build an ``mjls_of`` robot spec at the book's size (benchmarks/specs/ch6_apa_of_n24.yaml,
ch6_paa_pap_of_n48.yaml) with the LMI part of the certificate only, to compare its
simulation indexes (L2, E[τ]) with the one-point-per-phase golden specs.

The kind's full certificate (:func:`synth.methods.mjls_of.certify_mjls_of`, run by
``synth build`` of these specs: about 150 and 235 s of CPU in all) also checks the closed
loop independently of the LMIs: the generator's abscissa, the bounded-real Riccati
equations at γ and the achieved norm, on N·(2n)² = 3456 (N = 24) and 6912 (N = 48)
unknowns (:mod:`synth.solvers.mjls_ct`).  This script skips them, for a quicker look at the
indexes: its certificate keeps what it checks at the stored variables, every LMI of
Sect. 6.5 negative (written out densely, :func:`synth.solvers.mjls_of.lmi_max_eigs`) and the
controller equal to its formulas; by the derivation in :mod:`synth.solvers.mjls_of` that
implies the γ bound, but the artifact is labelled with ``closed_loop_not_rechecked`` in its
notes.

Run: ``PYTHONPATH=. python benchmarks/bench_mjls_of_run.py benchmarks/specs/ch6_apa_of_n24.yaml
--out /tmp/of24``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import synth.build as build_module
import synth.methods.mjls_of as methods
from synth.methods.mjls_of import MJLSOFProblem, MJLSOFSolution
from synth.solvers.mjls_of import balanced, lmi_max_eigs
from synth.verify import Certificate


def lmi_certificate(problem: MJLSOFProblem, solution: MJLSOFSolution) -> Certificate:
    """The LMI checks of ``certify_mjls_of`` only (module docstring)."""
    d, cert = solution.design, Certificate()
    eigs = lmi_max_eigs(balanced(problem.model, d.balance), d.X, d.Y, d.L, d.F,
                        d.gamma_lmi / d.balance.z)
    for key, vals in eigs.items():
        cert.figures[f"lmi_{key}_max_eig"] = float(np.max(vals))
        cert.checks[f"lmi_{key}_negative"] = bool(np.max(vals) < 0)
    cert.figures.update({"gamma": d.gamma, "gamma_opt": d.gamma_opt})
    cert.notes.append("closed_loop_not_rechecked: benchmark build, LMI checks only")
    return cert


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    # The kind's row names its stages' functions in synth.methods.mjls_of (looked up at each
    # use, synth.kinds.Stage): replace the certificate and the one-line result there.
    methods.certify_mjls_of = lmi_certificate
    methods.summary_mjls_of = (
        lambda p, s, c: f"gamma = {s.design.gamma:.6g} (LMI optimum {s.design.gamma_opt:.6g}) "
                        f"over {p.model.N} Markov states, LMI checks only")
    c0, w0 = time.process_time(), time.perf_counter()
    report = build_module.build(args.spec, args.out)
    print(report)
    print(f"build: {time.process_time() - c0:.1f} s CPU ({time.perf_counter() - w0:.1f} s wall)")


if __name__ == "__main__":
    main()
