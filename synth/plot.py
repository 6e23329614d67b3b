"""PNG plots: S and T against the inverse weights (as Fig. 2.6) and simulated runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from runtime.artifact import Artifact, Group
from runtime.events import Event
from synth.plot_layout import Margins, figure, plot_line, save

#: Decades shown either side of the frequency where σ̄(S) first reaches 0 dB.
CROSSOVER_DECADES = 3.0
#: Margins (inches) of the figures of simulated runs (``runs_figure``, ``markov_figure``): y
#: labels on the first column only, two-line case titles, x tick labels on the bottom row only.
RUNS_MARGINS = Margins(left=1.0, right=0.25, bottom=0.6, top=0.9, wgap=0.75, hgap=0.25)


def plot_artifact(artifact: Artifact, out_dir: Path) -> list[Path]:
    """Every plot the artifact has data for; returns the files written (none: see
    ``nothing_to_plot``). The folder is created only when something is written."""
    name = str(artifact.attrs["name"])
    written = []
    cert = artifact.root.get("certificate")
    if "S_sigma" in cert.items:
        out_dir.mkdir(parents=True, exist_ok=True)
        written.append(plot_sensitivities(cert, out_dir / f"{name}_sensitivity.png", name))
    written += _explicit_plots(artifact, out_dir, name)
    cases = _stored_cases(artifact)
    if cases:
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f"{name}_simulation.png"
        plot_runs(stored_runs(artifact), path, name)
        written.append(path)
    written += plot_cooperative(artifact, out_dir)
    from synth.plot_fdi import plot_fdi                 # Chapter 8 figures (Figs. 8.3-8.6)

    written += plot_fdi(artifact, out_dir, _save)
    if cases and artifact.root.has("problem/robot_model"):
        path = out_dir / f"{name}_markov.png"
        _save(markov_figure(markov_runs(artifact), name), path)
        written.append(path)
    return written


def _explicit_plots(artifact: Artifact, out_dir: Path, name: str) -> list[Path]:
    """An explicit plant's closed-loop frequency response against γ (``hinf``, ``h2``) and its
    stored simulated responses (``synth.plot_explicit``)."""
    from runtime.explicit_sim import has_explicit_simulation
    from synth.plot_explicit import (explicit_runs_figure, frequency_figure, has_closed_loop,
                                     stored_explicit_runs)

    written = []
    if has_closed_loop(artifact):
        out_dir.mkdir(parents=True, exist_ok=True)
        written.append(save(frequency_figure(artifact, name), out_dir / f"{name}_frequency.png"))
    runs = stored_explicit_runs(artifact) if has_explicit_simulation(artifact) else {}
    if runs:
        out_dir.mkdir(parents=True, exist_ok=True)
        written.append(save(explicit_runs_figure(runs, name), out_dir / f"{name}_simulation.png"))
    return written


def nothing_to_plot(artifact: Artifact) -> str:
    """The one-line reason ``plot_artifact`` wrote nothing for this artifact."""
    return (f"{artifact.path}: nothing to plot (kind {artifact.attrs['kind']}): its certificate has no "
            "S/T against weights and it stores no simulated cases (add a 'simulation' section, "
            "docs/specs.md)")


def _stored_cases(artifact: Artifact) -> dict:
    """The robot cases of ``/simulation`` (an explicit plant's are plotted by ``_explicit_plots``)."""
    from runtime.explicit_sim import has_explicit_simulation

    if not artifact.root.has("simulation") or has_explicit_simulation(artifact):
        return {}
    return {k: v for k, v in artifact.root.get("simulation").items.items()
            if isinstance(v, Group) and "t" in v.items}


def crossover_window(w: np.ndarray, s_sigma: np.ndarray, decades: float = CROSSOVER_DECADES) -> np.ndarray:
    """Boolean mask of ``w`` within ``decades`` of the first frequency where σ̄(S) ≥ 1 (0 dB),
    the whole grid when σ̄(S) never reaches 0 dB on it."""
    above = np.flatnonzero(s_sigma >= 1.0)
    if not above.size:
        return np.ones(w.shape, bool)
    wc = w[above[0]]
    return (w >= wc * 10.0**-decades) & (w <= wc * 10.0**decades)


def crossover_frequency(w: np.ndarray, s_sigma: np.ndarray) -> float | None:
    """First ω of the grid where σ̄(S) reaches 0 dB, interpolated in log ω and dB; None if never."""
    above = np.flatnonzero(s_sigma >= 1.0)
    if not above.size:
        return None
    k = above[0]
    if k == 0:
        return float(w[0])
    d0, d1 = 20 * np.log10(s_sigma[k - 1]), 20 * np.log10(s_sigma[k])
    x0, x1 = np.log10(w[k - 1]), np.log10(w[k])
    return float(10 ** (x0 + (0.0 - d0) * (x1 - x0) / (d1 - d0)))


def plot_sensitivities(cert: Group, path: Path, title: str) -> Path:
    """``sensitivity_figure`` written to ``path``."""
    return _save(sensitivity_figure(cert, title), path)


def sensitivity_figure(cert: Group, title: str):
    """σ̄(S) against |W_e⁻¹| and σ̄(T) against |W_Δ⁻¹| (Eqs. 2.12–2.13, Fig. 2.6), over a few
    decades either side of the crossover (``CROSSOVER_DECADES``); ``title`` on every panel."""
    w, S = cert.items["frequency"], cert.items["S_sigma"]
    keep = crossover_window(w, S)
    wc = crossover_frequency(w, S)
    fig, axes = figure(1, 2, (10, 4.2), Margins(0.8, 0.2, 0.62, 0.7, wgap=0.9))
    for ax, sig, inv, label, wlabel, what in (
            (axes[0], "S_sigma", "We_inv", r"$\bar\sigma(S)$", r"$|W_e^{-1}|$", "sensitivity S (2.12)"),
            (axes[1], "T_sigma", "Wdelta_inv", r"$\bar\sigma(T)$", r"$|W_\Delta^{-1}|$",
             "complementary sensitivity T (2.13)")):
        ax.semilogx(w[keep], 20 * np.log10(cert.items[sig][keep]), "k", label=label)
        ax.semilogx(w[keep], 20 * np.log10(cert.items[inv][keep]), "k--", label=wlabel)
        if wc is not None:
            ax.axvline(wc, color="tab:red", ls=":", lw=1.0, label=rf"$\omega_c$ = {wc:.3g} rad/s")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_xlabel("ω (rad/s)")
        ax.set_ylabel("dB")
        ax.grid(True, which="major", alpha=0.4)
        ax.grid(True, which="minor", alpha=0.12)
        ax.legend(fontsize=8)
        ax.set_title(f"{title}: {what}", fontsize=10)
    fig.suptitle(f"{title}: loop shapes against the inverse weights (Fig. 2.6)", fontsize=11)
    return fig


def _save(fig, path) -> Path:
    """``plot_layout.save``: the writer ``plot_artifact`` hands the Chapter 8 figures."""
    return save(fig, path)


def stored_runs(artifact: Artifact) -> dict:
    """The stored simulated cases of ``artifact`` by name, as ``runs_figure`` takes them."""
    return {k: StoredRun(v) for k, v in sorted(_stored_cases(artifact).items())}


class StoredRun:
    """A stored simulation case with the attribute names of runtime.sim.Result."""

    def __init__(self, group: Group):
        self.t, self.q, self.q_ref, self.tau = (group.items[k] for k in ("t", "q", "q_ref", "tau"))
        self.tau_disturbance = group.items.get("tau_disturbance", np.zeros_like(self.tau))
        self.indexes = {k: float(v) for k, v in group.attrs.items() if np.ndim(v) == 0}
        self.law = group.items.get("law")            # a supervisor's running law (phase) index
        events = group.items.get("events")
        self.events = () if events is None else tuple(
            Event(float(t), str(what), int(joint)) for t, what, joint in
            zip(events.items["time"], events.items["what"], events.items["joint"]))


def phase_starts(t: np.ndarray, law) -> list[tuple[float, int]]:
    """(time, 1-based phase) where a supervisor's logged law index changes (Chapter 5 control
    phases, Figs. 5.2–5.9); none without a ``law`` log."""
    if law is None:
        return []
    law = np.asarray(law, float)
    changes = np.flatnonzero(np.isfinite(law[1:]) & (law[1:] != law[:-1])) + 1
    return [(float(t[k]), int(law[k]) + 1) for k in changes]


def _event_label(event) -> str:
    """``t_f`` for a fault (as the book's figures), else the event's name, with the joint."""
    name = "t_f" if event.what.startswith("fault") else event.what.replace("_", " ")
    return f"{name} (joint {event.joint + 1})" if event.joint >= 0 else name


def case_title(name: str, indexes: dict) -> str:
    """``case`` and, when the run has them, L2[x̃] (2.23) and E[τ] (2.24) over [0, t_r]."""
    parts = []
    if "L2" in indexes:
        parts.append(rf"$L_2[\tilde x]$ = {indexes['L2']:.4g}")
    if "E_tau" in indexes:
        parts.append(rf"$E[\tau]$ = {indexes['E_tau']:.4g} N m s")
    if parts and "t_r" in indexes:
        parts[-1] += rf"  ($t_r$ = {indexes['t_r']:g} s)"
    head = name.replace("_", " ")
    return head if not parts else head + "\n" + ",  ".join(parts)


def plot_runs(results: dict, path, title: str) -> Path:
    """``runs_figure`` written to ``path``."""
    return _save(runs_figure(results, title), path)


def runs_figure(results: dict, title: str):
    """One column per case: joint positions with their references (dashed), the tracking error
    q^d − q, the applied torques and, when any case has one, the disturbance torque; the run's
    events (faults as t_f, brakes, mode jumps) and a supervisor's phase changes are marked on
    every panel."""
    with_disturbance = any(np.any(r.tau_disturbance != 0) for r in results.values())
    rows = ["q", "e", "tau"] + (["d"] if with_disturbance else [])
    ncol = len(results)
    fig, axes = figure(len(rows), ncol, (max(4.6 * ncol, 7.0), 2.5 * len(rows) + 0.8), RUNS_MARGINS,
                       squeeze=False, sharex="col")
    ylabels = {"q": "joint position (deg)", "e": "tracking error $q^d - q$ (deg)",
               "tau": "applied torque τ (N m)", "d": "disturbance torque (N m)"}
    for col, (name, r) in enumerate(results.items()):
        ax = dict(zip(rows, axes[:, col]))
        colors = []
        for j in range(r.q.shape[1]):
            line = plot_line(ax["q"], r.t, np.rad2deg(r.q[:, j]), label=rf"$q_{j + 1}$")
            colors.append(line.get_color())
            plot_line(ax["q"], r.t, np.rad2deg(r.q_ref[:, j]), "--", color=line.get_color(), lw=0.9)
            plot_line(ax["e"], r.t, np.rad2deg(r.q_ref[:, j] - r.q[:, j]), color=line.get_color(),
                      label=rf"$q^d_{j + 1} - q_{j + 1}$")
            plot_line(ax["tau"], r.t, r.tau[:, j], color=line.get_color(), label=rf"$\tau_{j + 1}$")
            if "d" in ax and np.any(r.tau_disturbance != 0):
                plot_line(ax["d"], r.t, r.tau_disturbance[:, j], color=line.get_color(),
                          label=rf"$d_{j + 1}$")
        handles, labels = ax["q"].get_legend_handles_labels()
        handles.append(Line2D([], [], color="0.2", ls="--", lw=0.9))
        labels.append(r"reference $q^d$")
        ax["q"].legend(handles, labels, fontsize=7, loc="best")
        if "d" in ax and not np.any(r.tau_disturbance != 0):
            ax["d"].text(0.5, 0.5, "no disturbance in this case", transform=ax["d"].transAxes,
                         ha="center", va="center", fontsize=9, color="0.4")
            ax["d"].set_yticks([])
        ax["e"].axhline(0.0, color="0.5", lw=0.6)
        for event in r.events:
            for a in axes[:, col]:
                a.axvline(event.time, color="0.3", ls=":", lw=1.0)
            ax["q"].annotate(_event_label(event), (event.time, 1.0), xycoords=("data", "axes fraction"),
                             xytext=(3, -12), textcoords="offset points", fontsize=8)
        law = getattr(r, "law", None)
        if law is None and hasattr(r, "logs"):      # a live runtime.sim.Result
            law = r.logs.get("law")
        for time, phase in phase_starts(r.t, law):
            for a in axes[:, col]:
                a.axvline(time, color="C3", ls="-.", lw=0.9)
            ax["q"].annotate(f"phase {phase}", (time, 0.0), xycoords=("data", "axes fraction"),
                             xytext=(3, 4), textcoords="offset points", fontsize=8, color="C3")
        ax["q"].set_title(case_title(name, getattr(r, "indexes", {})), fontsize=10)
        axes[-1, col].set_xlabel("t (s)")
        for key, a in ax.items():
            a.grid(True, alpha=0.3)
            if col == 0:
                a.set_ylabel(ylabels[key], fontsize=9)
            if key not in ("q", "d") or ("d" in ax and key == "d" and np.any(r.tau_disturbance != 0)):
                a.legend(fontsize=7, loc="best")
    fig.suptitle(f"{title}: simulated runs", fontsize=12)
    return fig


# ---------------------------------------------------------------------- cooperative arms (Chap. 7)


def plot_cooperative(artifact: Artifact, out_dir: Path) -> list[Path]:
    """The Chapter 7 figures an artifact has data for: the capacity of every case along the
    path with its DLCC (as Fig. 7.9) for a ``dlcc`` artifact, and for a simulated
    ``cooperative_hybrid`` one (or a detector built on it, or a Chapter 9 design) the load
    pose against the desired one and the squeeze forces against their set-points, recomputed
    from the stored run (as Figs. 7.7–7.8, 8.3–8.4 and 9.4–9.11, named in the title)."""
    from synth.kinds import KINDS          # the kinds' loaders; plot.py is imported by the CLI only

    name = str(artifact.attrs["name"])
    root = artifact.root
    written = []
    if root.has("solution/capacity") and root.has("solution/dlcc"):
        out_dir.mkdir(parents=True, exist_ok=True)
        problem, solution = KINDS["dlcc"].load(artifact)
        written.append(_save(capacity_figure(problem, solution, name), out_dir / f"{name}_dlcc.png"))
    if root.has("problem/squeeze_free") and _stored_cases(artifact):
        from runtime.stored import robot_from_group
        from synth.problems.cooperative_hybrid import load_series

        problem, _ = KINDS[str(artifact.attrs["kind"])].load(artifact)
        problem = getattr(problem, "hybrid", problem)    # a detector's design wraps the hybrid one
        problem = getattr(problem, "setup", problem)     # the Chapter 9 designs wrap their setup
        plant = robot_from_group(root.get("simulation/plant"))
        series = {case: load_series(plant, problem.path(), g.items["t"], g.items["q"], g.items["qd"],
                                    g.items["tau"]) for case, g in sorted(_stored_cases(artifact).items())}
        out_dir.mkdir(parents=True, exist_ok=True)
        written.append(_save(load_figure(series, problem, name, load_figure_source(artifact)),
                             out_dir / f"{name}_load.png"))
    return written


def capacity_figure(problem, solution, title: str):
    """m_o* of every sample against time, one line per case, and the DLCC per case as bars
    (Fig. 7.9); infinite capacities (no torque needed) are clipped to the top of the axis."""
    fig, (ax_t, ax_b) = figure(1, 2, (12, 4.4), Margins(0.7, 0.2, 1.0, 0.7, wgap=0.65),
                               gridspec_kw={"width_ratios": [3, 2]})
    finite = solution.capacity[np.isfinite(solution.capacity)]
    top = 1.1 * finite.max() if finite.size else 1.0
    for c, case in enumerate(problem.cases):
        times = np.linspace(0.0, case.duration, problem.samples)
        ax_t.plot(times / case.duration, np.minimum(solution.capacity[c], top),
                  label=f"{case.name} ({case.duration:g} s)")
    ax_t.set_xlabel("t / duration")
    ax_t.set_ylabel("capacity $m_o^*$ (kg)")
    ax_t.set_ylim(0.0, top)
    ax_t.grid(True, alpha=0.3)
    ax_t.legend(fontsize=7, ncol=2)
    ax_t.set_title("per-sample capacity (7.44)–(7.47)", fontsize=10)
    names = [f"{c.name}\n{c.duration:g} s" for c in problem.cases]
    bars = ax_b.bar(range(len(names)), solution.dlcc, color="0.55")
    for bar, value in zip(bars, solution.dlcc):
        ax_b.annotate(f"{value:.2f}", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                      ha="center", va="bottom", fontsize=8)
    ax_b.set_xticks(range(len(names)), names, fontsize=7, rotation=45)
    ax_b.set_ylabel("DLCC (kg)")
    ax_b.set_title(f"DLCC per configuration, τ_max = {problem.torque_limit:g} N m", fontsize=10)
    ax_b.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{title}: dynamic load-carrying capacity (Fig. 7.9)", fontsize=11)
    return fig


#: The book's figures of the load pose and squeeze forces of the Chapter 9 designs, by (kind,
#: passive joints, arc of Sect. 9.8): the Sect. 9.8 quasi-LPV and game runs appear in
#: Tables 9.5–9.6 only.
_CHAPTER_9_FIGURES = {
    ("cooperative_lpv", False, False): "Fig. 9.4",
    ("cooperative_lpv", True, False): "Figs. 9.6, 9.8",
    ("cooperative_game", False, False): "Fig. 9.5",
    ("cooperative_game", True, False): "Fig. 9.7",
    ("cooperative_neural", False, True): "Fig. 9.10",
    ("cooperative_neural", True, True): "Fig. 9.11",
    ("cooperative_lpv", False, True): "Sect. 9.8, Table 9.5",
    ("cooperative_lpv", True, True): "Sect. 9.8, Table 9.6",
    ("cooperative_game", False, True): "Sect. 9.8, Table 9.5",
    ("cooperative_game", True, True): "Sect. 9.8, Table 9.6",
}


def load_figure_source(artifact: Artifact) -> str:
    """Where the book shows what :func:`load_figure` draws for a cooperative ``artifact``: by
    its kind, whether /problem/passive has a passive joint and whether the path is the arc of
    Sect. 9.8 (/problem/arc_center), the figures (the table of the indexes where the book has
    no figure), or the chapter alone for a Chapter 9 combination the book does not run."""
    kind, root = str(artifact.attrs["kind"]), artifact.root
    if kind == "cooperative_hybrid":
        return "Figs. 7.7–7.8"
    if kind == "fdi_cooperative":
        return "Figs. 8.3, 8.4, 8.6"
    passive = bool(np.any(root.get("problem/passive")))
    return _CHAPTER_9_FIGURES.get((kind, passive, root.has("problem/arc_center")), "Chap. 9")


def load_figure(series: dict, problem, title: str, source: str):
    """Per case (column): load position x_o, y_o (m) and orientation φ_o (deg) with the desired
    ones (dashed), and the squeeze forces f_x, f_y (N) and torque η (N m) of arm A's block
    with the set-points of the controlled components (dotted), as Figs. 7.7–7.8, 8.3–8.4,
    9.4–9.11; ``source`` (:func:`load_figure_source`) names the book's figure in the title."""
    fig, axes = figure(3, len(series), (max(5.5 * len(series), 7.0), 8.5),
                       Margins(0.9, 1.1, 0.6, 0.7, wgap=1.75, hgap=0.25), squeeze=False, sharex="col")
    labels = (("$f_x$ (N)", "fx"), ("$f_y$ (N)", "fy"), (r"$\eta$ (N m)", "eta"))
    for col, (case, s) in enumerate(series.items()):
        ax_p, ax_a, ax_s = axes[:, col]
        for j, label in enumerate(("$x_o$", "$y_o$")):
            line = plot_line(ax_p, s.t, s.pose[:, j], label=label)
            plot_line(ax_p, s.t, s.pose_ref[:, j], "--", color=line.get_color(), lw=0.9)
        plot_line(ax_a, s.t, np.rad2deg(s.pose[:, 2]), label=r"$\phi_o$")
        plot_line(ax_a, s.t, np.rad2deg(s.pose_ref[:, 2]), "--", color="0.3", lw=0.9, label="desired")
        ax_s2 = ax_s.twinx()
        for j, (label, key) in enumerate(labels):
            target = ax_s2 if key == "eta" else ax_s
            kind = "free" if problem.free[j] else "controlled"
            line = plot_line(target, s.t, s.squeeze[:, j], color=f"C{j}", label=f"{label}, {kind}")
            if not problem.free[j]:
                target.axhline(problem.setpoint[j], color=line.get_color(), ls=":", lw=1.0)
        ax_p.set_ylabel("load position (m)")
        ax_a.set_ylabel("orientation (deg)")
        ax_s.set_ylabel("squeeze force (N)")
        ax_s2.set_ylabel("squeeze torque (N m)")
        handles = ax_s.get_legend_handles_labels()[0] + ax_s2.get_legend_handles_labels()[0]
        ax_s.legend(handles, [h.get_label() for h in handles], fontsize=7, loc="best")
        ax_p.legend(fontsize=7, loc="best")
        ax_a.legend(fontsize=7, loc="best")
        ax_p.set_title(f"{case}: {problem.configuration} (dashed: desired, dotted: set-points)",
                       fontsize=10)
        ax_s.set_xlabel("t (s)")
        for a in (ax_p, ax_a, ax_s):
            a.grid(True, alpha=0.3)
    fig.suptitle(f"{title}: load pose and squeeze forces ({source})", fontsize=11)
    return fig


# ---------------------------------------------------------------------- Markovian control (Chap. 6)

class MarkovRun:
    """A stored case of a robot-form MJLS artifact with its Markov states (Figs. 6.7–6.17).

    ``detected``: the 1-based Markov state the law ran (its ``markov_state`` log: the
    configuration it was told of, its control phase, the nearest linearization point);
    ``realized``: the state of the arm's true configuration at the same point and phase,
    i.e. the one the law would have run had it known each fault at once (the block it enters
    from its running block, ``RobotMarkovLaw.entered``).  ``marks``: (time, label) of the
    faults (t_f), of each change of the detected configuration (t_d) and of each control-phase
    change within a configuration (t_r, a free joint settled and braked).
    """

    def __init__(self, run: StoredRun, group: Group, law):
        self.t, self.q, self.q_ref, self.tau = run.t, run.q, run.q_ref, run.tau
        block = group.items["markov_block"]
        point = group.items["markov_point"]
        self.detected = group.items["markov_state"]
        codes = group.items["actuation"]
        self.realized = np.full(self.t.size, np.nan)
        for k in np.flatnonzero(np.isfinite(block)):
            b, true = int(block[k]), "".join("A" if c == 0 else "P" for c in codes[k])
            if true != law.block_configurations[b]:
                b = law.entered(b, true)
            self.realized[k] = law.state_of[b, int(point[k]) - 1] + 1
        self.marks = [(e.time, f"$t_f$ (joint {e.joint + 1})") for e in run.events
                      if e.what.startswith("fault")]
        known = np.flatnonzero(np.isfinite(block))
        for k0, k1 in zip(known, known[1:]):
            b0, b1 = int(block[k0]), int(block[k1])
            if b0 != b1:
                same = law.block_configurations[b0] == law.block_configurations[b1]
                self.marks.append((float(self.t[k1]), ("$t_r$ " if same else "$t_d$ ")
                                   + law.block_names[b1].replace("_", " ")))
        self.indexes = run.indexes


def markov_runs(artifact: Artifact) -> dict:
    """The stored cases of a robot-form MJLS artifact as :class:`MarkovRun` by name."""
    from runtime.detectors_torque import TorqueFaultDetector
    from runtime.laws.markov_robot import robot_markov_law

    law = robot_markov_law(artifact, str(artifact.attrs["kind"]))
    if isinstance(law, TorqueFaultDetector):
        law = law.law
    return {k: MarkovRun(StoredRun(g), g, law) for k, g in sorted(_stored_cases(artifact).items())
            if "markov_state" in g.items}


def markov_figure(runs: dict, title: str):
    """One column per case, as Figs. 6.7–6.17: joint positions with their references, the
    Markov state (detected: the one the law ran; realized: that of the true configuration)
    and the applied torques, the fault (t_f), detection (t_d) and phase-change (t_r) times
    marked on every panel."""
    ncol = len(runs)
    fig, axes = figure(3, ncol, (max(4.8 * ncol, 7.0), 8.6), RUNS_MARGINS, squeeze=False, sharex="col")
    for col, (name, r) in enumerate(runs.items()):
        ax_q, ax_s, ax_t = axes[:, col]
        for j in range(r.q.shape[1]):
            line = plot_line(ax_q, r.t, np.rad2deg(r.q[:, j]), label=rf"$q_{j + 1}$")
            plot_line(ax_q, r.t, np.rad2deg(r.q_ref[:, j]), "--", color=line.get_color(), lw=0.9)
            plot_line(ax_t, r.t, r.tau[:, j], color=line.get_color(), label=rf"$\tau_{j + 1}$")
        ax_s.step(r.t, r.realized, where="post", color="0.55", lw=2.4, label="realized")
        ax_s.step(r.t, r.detected, where="post", color="C3", lw=1.2, label="detected (law)")
        for k, (time, label) in enumerate(sorted(r.marks)):     # labels staggered downwards
            for a in (ax_q, ax_s, ax_t):
                a.axvline(time, color="0.3", ls=":", lw=1.0)
            ax_s.annotate(label, (time, 1.0), xycoords=("data", "axes fraction"),
                          xytext=(3, -12 - 11 * (k % 4)), textcoords="offset points", fontsize=8)
        ax_q.set_title(case_title(name, r.indexes), fontsize=10)
        ax_q.set_ylabel("joint position (deg)", fontsize=9)
        ax_s.set_ylabel("Markov state", fontsize=9)
        ax_t.set_ylabel("applied torque τ (N m)", fontsize=9)
        ax_t.set_xlabel("t (s)")
        for a in (ax_q, ax_s, ax_t):
            a.grid(True, alpha=0.3)
            a.legend(fontsize=7, loc="best")
    fig.suptitle(f"{title}: joint positions, Markov states and torques", fontsize=12)
    return fig
