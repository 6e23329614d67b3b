"""``synth``: build, verify, show, simulate, plot and export gain artifacts; run Monte Carlo campaigns.

Exit codes: 0 done; 1 the problem has no solution or a certificate failed; 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.artifact import read_artifact
from runtime.errors import ArtifactError, ExpressionError
from runtime.sim_collector import collector_paused
from synth import __version__
from synth.errors import SpecError, SynthesisError

EXIT_OK, EXIT_NO_SOLUTION, EXIT_BAD_INPUT = 0, 1, 2


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (SpecError, ArtifactError, ExpressionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SynthesisError as exc:
        print(f"no solution: {exc}", file=sys.stderr)
        return EXIT_NO_SOLUTION
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:             # output piped into e.g. `head`: not an error of ours
        sys.stderr.close()
        return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="synth", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"synth {__version__}")
    sub = parser.add_subparsers(required=True, metavar="COMMAND")

    p = sub.add_parser("build", help="build artifacts from specs (files or folders)")
    p.add_argument("specs", nargs="+", metavar="SPEC|DIR")
    p.add_argument("-o", "--out", default="artifacts", help="output folder (default: artifacts)")
    p.add_argument("-j", "--jobs", type=_positive_int, default=1,
                   help="parallel builds in local processes (default 1: one after the other)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="build on the Dask distributed cluster at ADDRESS (tcp://host:8786)")
    p.add_argument("--sign-key-file", metavar="FILE", type=_key,
                   help="sign each artifact with HMAC-SHA256 under the bytes of FILE")
    p.set_defaults(run=_build)

    p = sub.add_parser("verify", help="recompute certificates from artifacts alone (files or folders)")
    p.add_argument("artifacts", nargs="+", metavar="ARTIFACT|DIR")
    p.add_argument("--key-file", metavar="FILE", type=_key,
                   help="refuse artifacts not signed under the bytes of FILE")
    p.set_defaults(run=_verify)

    p = sub.add_parser("show", help="print artifacts' summaries (files or folders)")
    p.add_argument("artifacts", nargs="+", metavar="ARTIFACT|DIR")
    p.set_defaults(run=_show)

    p = sub.add_parser("simulate", help="run an artifact's (or a spec's) simulation cases")
    p.add_argument("target", metavar="ARTIFACT|SPEC")
    p.add_argument("--plot", metavar="FILE", help="also write joint positions and torques as PNG")
    p.set_defaults(run=_simulate)

    p = sub.add_parser("campaign", help="Monte Carlo runs of an artifact's stored case "
                                        "(fault times, joints, loads, noise)")
    p.add_argument("campaign", metavar="CAMPAIGN.yaml")
    p.add_argument("-o", "--out", metavar="FILE", help="result file (default: the campaign's name with .h5, here)")
    p.add_argument("-w", "--workers", type=_positive_int,
                   help="local worker processes (default: one per core; 1 runs in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on the Dask distributed cluster at ADDRESS (tcp://host:8786)")
    p.set_defaults(run=_campaign)

    p = sub.add_parser("plot", help="S and T against the inverse weights, and the simulated runs, as PNG")
    p.add_argument("artifact")
    p.add_argument("-o", "--out", default=".", help="output folder (default: .)")
    p.set_defaults(run=_plot)

    p = sub.add_parser("export", help="export an artifact for other controllers")
    p.add_argument("artifact")
    p.add_argument("--to", choices=("json", "mat", "c"), required=True)
    p.add_argument("-o", "--output", help="output file for json and mat (default: the "
                   "artifact's path with the new suffix); directory for c (default: the "
                   "artifact's directory)")
    p.add_argument("--with-traces", action="store_true",
                   help="json: keep the simulation traces (left out by default)")
    p.set_defaults(run=_export)
    return parser


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}")
    return value


def _key(text: str) -> bytes:
    """The signing key: every byte of the file ``text`` names."""
    try:
        key = Path(text).read_bytes()
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot read key file {text}: {exc.strerror}") from None
    if not key:
        raise argparse.ArgumentTypeError(f"key file {text} is empty")
    return key


def _build(args) -> int:
    """Build every spec through the campaign runner; the exit code is the worst build's.

    One after the other, each build is announced before it starts; in parallel (several jobs
    and specs, or a scheduler), each result is printed as it arrives, prefixed with its spec.
    """
    with collector_paused():                # about 100 collections while these import
        from synth.build import specs_in
        from synth.campaign import CampaignError, run_campaign

    specs = [str(s) for target in args.specs for s in specs_in(target)]
    parallel = args.scheduler is not None or (args.jobs > 1 and len(specs) > 1)

    def announce(done: int) -> None:
        if len(specs) > 1 and done < len(specs):
            print(f"[{done + 1}/{len(specs)}] building {specs[done]} ...", flush=True)

    def report(done: int, total: int, outcome) -> None:
        code, text = _build_result(outcome)
        if parallel:
            text = f"[{done}/{total}] {outcome.label}: {text}"
        print(text, file=sys.stderr if code != EXIT_OK else sys.stdout, flush=True)
        if not parallel:
            announce(done)

    if not parallel:
        announce(0)
    try:
        outcomes = run_campaign(_build_one, [BuildJob(s, args.out, args.sign_key_file) for s in specs], workers=args.jobs,
                                scheduler=args.scheduler, progress=report, label=lambda job: job.spec)
    except CampaignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return max((_build_result(o)[0] for o in outcomes), default=EXIT_OK)


@dataclass(frozen=True)
class BuildJob:
    """One spec to build into ``out``: a campaign job."""

    spec: str
    out: str
    sign_key: bytes | None = None


def _build_result(outcome) -> tuple[int, str]:
    """A build outcome's exit code and text; a build that crashed counts as a failed build."""
    if outcome.ok:
        return outcome.value
    return EXIT_NO_SOLUTION, f"failed: {outcome.error}: {outcome.message}"


def _build_one(job: BuildJob) -> tuple[int, str]:
    """Build one spec and return (exit code, report text); never raises for bad input."""
    from synth.build import build
    from synth.show import case_line

    spec = job.spec
    try:
        report = build(spec, job.out, job.sign_key)
    except (SpecError, ArtifactError, ExpressionError) as exc:
        return EXIT_BAD_INPUT, f"error: {exc}"
    except SynthesisError as exc:
        return EXIT_NO_SOLUTION, f"no solution: {spec}: {exc}"
    if report.diverged:
        verdict = ("the certified design diverged in simulation case " + ", ".join(
            f"'{case}' ({reason})" for case, reason in report.diverged.items()) + "; written unverified")
    elif report.passed:
        verdict = "certificate passed"
    else:
        verdict = "certificate FAILED: " + ", ".join(report.failed_checks)
    lines = [f"{report.kind} {Path(report.artifact).stem}: {report.result}; {verdict}", f"  wrote {report.artifact}"]
    for case, idx in report.indexes.items():
        lines.append("  " + case_line(case, idx))
    return (EXIT_OK if report.passed else EXIT_NO_SOLUTION), "\n".join(lines)


def _verify(args) -> int:
    from synth.kinds import KINDS

    worst = EXIT_OK
    for path in artifacts_in(args.artifacts):
        artifact = read_artifact(path, allow_unverified=True, key=args.key_file)
        kind = KINDS.get(artifact.kind)
        if kind is None:
            raise ArtifactError(f"{path}: unknown kind '{artifact.kind}'")
        try:
            problem, solution = kind.load(artifact)
        except ArtifactError as exc:
            raise ArtifactError(f"{path}: {exc}") from None
        cert = kind.certify(problem, solution)
        stored = artifact.root.get("certificate").attrs
        mismatched = [k for k, v in cert.figures.items() if k in stored and not _same_figure(stored[k], v)]
        ok = cert.passed and bool(stored.get("passed")) and not mismatched
        failed_at_build = [k[len("check_"):] for k, v in stored.items() if k.startswith("check_") and not v]
        if cert.passed and mismatched:
            detail = "stored figures differ: " + ", ".join(mismatched)
        elif cert.passed and not ok:
            detail = "failed when built: " + ", ".join(failed_at_build)
        elif cert.passed:
            detail = "all checks pass"
        else:
            detail = "failed: " + ", ".join(cert.failed_checks)
        print(f"{path}: {'verified' if ok else 'NOT verified'} ({detail})")
        worst = max(worst, EXIT_OK if ok else EXIT_NO_SOLUTION)
    return worst


def _same_figure(stored, value: float) -> bool:
    """Whether a stored certificate figure is a float equal to the recomputed ``value``."""
    if not (isinstance(stored, np.ndarray) and stored.ndim == 0 and stored.dtype.kind == "f"):
        return False
    return bool(np.isclose(float(stored), value, rtol=1e-6, atol=1e-12)
                or (np.isinf(value) and float(stored) == value))


def _show(args) -> int:
    from synth.show import describe

    for path in artifacts_in(args.artifacts):
        print(describe(read_artifact(path, allow_unverified=True)))
    return EXIT_OK


def artifacts_in(targets: list[str]) -> list[str]:
    """Artifact files, each folder among ``targets`` replaced by its ``*.h5`` files (sorted)."""
    found = []
    for target in map(Path, targets):
        if target.is_dir():
            inside = sorted(target.glob("*.h5"))
            if not inside:
                raise ArtifactError(f"no *.h5 artifacts in folder {target}")
            found.extend(map(str, inside))
        else:
            found.append(str(target))
    return found


def _simulate(args) -> int:
    """Re-run an artifact's stored cases; a spec is read (and refused without a runnable
    ``simulation`` section) before it is built into a temporary folder and run."""
    target = Path(args.target)
    if target.suffix in (".yaml", ".yml"):
        import tempfile

        from synth.build import build, kind_of, read_problem
        from synth.spec import load_spec
        spec = load_spec(target)                     # refuse before solving, not after
        if getattr(read_problem(kind_of(spec), spec), "simulation", None) is None:
            form = "robot" if spec.root.has("robot") else "explicit-plant"
            print(f"error: {target}: cannot be simulated: this {form} {spec.root.raw('kind')} spec "
                  "has no 'simulation' section (docs/specs.md)", file=sys.stderr)
            return EXIT_BAD_INPUT
        with tempfile.TemporaryDirectory() as tmp:
            report = build(target, tmp)
            if not report.passed:
                print(f"no solution: {target}: certificate failed ({', '.join(report.failed_checks)}); "
                      "nothing simulated", file=sys.stderr)
                return EXIT_NO_SOLUTION
            return _simulate_artifact(report.artifact, args.plot)
    return _simulate_artifact(args.target, args.plot)


def _simulate_artifact(path: str, plot_file: str | None) -> int:
    from runtime.explicit_sim import has_explicit_simulation
    from synth.explicit_runs import simulate_explicit_artifact
    from synth.show import simulate_artifact

    artifact = read_artifact(path)
    if has_explicit_simulation(artifact):
        return simulate_explicit_artifact(artifact, plot_file)
    return simulate_artifact(path, plot_file)


def _campaign(args) -> int:
    """Run a campaign file, print each run as it finishes, then the summary; write the results.

    Exit 0 when every run finished or diverged (divergence is a result), 1 when some run
    failed otherwise, 2 for a bad campaign file or an unreachable scheduler.
    """
    from synth.campaign import CampaignError
    from synth.monte_carlo import load_campaign, run_monte_carlo, table, write_results

    campaign = load_campaign(args.campaign)
    out = Path(args.out or f"{campaign.name}.h5")

    def report(done: int, total: int, outcome) -> None:
        if outcome.ok:
            text = "   ".join(f"{k} = {v:.4g}" for k, v in outcome.value.indexes.items())
        else:
            text = ("diverged: " if outcome.error == "FloatingPointError" else f"failed: {outcome.error}: ") \
                + outcome.message
        print(f"[{done}/{total}] {outcome.label}: {text}", flush=True)

    try:
        result = run_monte_carlo(campaign, workers=args.workers, scheduler=args.scheduler, progress=report)
    except CampaignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    write_results(out, result)
    print(table(result))
    print(f"wrote {out}")
    for outcome in result.failed:
        print(f"{outcome.label} failed: {outcome.error}: {outcome.message}", file=sys.stderr)
    return EXIT_NO_SOLUTION if result.failed else EXIT_OK


def _plot(args) -> int:
    """Exit 0 also when the artifact has nothing to plot (one line says so, nothing is written):
    a valid artifact without plottable data is not bad input."""
    from synth.plot import nothing_to_plot, plot_artifact

    artifact = read_artifact(args.artifact, allow_unverified=True)
    written = plot_artifact(artifact, Path(args.out))
    for path in written:
        print(f"wrote {path}")
    if not written:
        print(nothing_to_plot(artifact))
    return EXIT_OK


def _export(args) -> int:
    """JSON or MAT file, or the C header/source pair (``docs/export.md``)."""
    from synth.export import export_json
    from synth.export_c import export_c
    from synth.export_mat import export_mat

    artifact = read_artifact(args.artifact, allow_unverified=True)
    if args.to == "c":
        try:
            written = export_c(artifact, Path(args.output or Path(args.artifact).parent))
        except ValueError as exc:
            print(f"error: {args.artifact}: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    else:
        out = Path(args.output or Path(args.artifact).with_suffix(f".{args.to}"))
        if args.to == "json":
            export_json(artifact, out, with_traces=args.with_traces)
        else:
            export_mat(artifact, out)
        written = (out,)
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
