"""The Chapter 8 figures of a simulated ``fdi_cooperative`` artifact (Figs. 8.3–8.6): per case
the load position and orientation against the desired ones in force (re-planned after a
reconfiguration), the squeeze forces recomputed from the stored run on the plant (brake
torques included), and the residuals (8.13), with the fault, detection, isolation and
reconfiguration times marked."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.artifact import Artifact


@dataclass(frozen=True)
class FdiMarks:
    """Times (s, NaN: none) of a run: the actuator fault, the first detection (a kinematic
    test firing, or a declared FSJF/LJF) and the isolation (a joint named), and the switch
    to the reconfigured law."""

    fault: float
    detection: float
    isolation: float
    reconfiguration: float


def _first(t: np.ndarray, mask: np.ndarray) -> float:
    k = np.flatnonzero(mask)
    return float(t[k[0]]) if k.size else float("nan")


def fdi_marks(t, logs: dict, events=()) -> FdiMarks:
    """The :class:`FdiMarks` of a run from its logs (``runtime.laws.fdi`` status names)."""
    t = np.asarray(t)
    faults = [e.time for e in events if e.what.startswith("fault")]
    declared = np.asarray(logs["fdi_fault"]) >= 0
    detected = declared | (np.asarray(logs["jpf_detected"]) > 0) | (np.asarray(logs["jvf_detected"]) > 0)
    isolated = declared | (np.asarray(logs["jpf_joint"]) >= 0) | (np.asarray(logs["jvf_joint"]) >= 0)
    law = logs.get("law")
    return FdiMarks(min(faults) if faults else float("nan"), _first(t, detected),
                    _first(t, isolated),
                    float("nan") if law is None else _first(t, np.asarray(law) > 0))


def has_fdi_runs(artifact: Artifact) -> bool:
    """Whether the artifact stores simulated cases with the FDI law's logs."""
    root = artifact.root
    if not root.has("simulation") or str(artifact.attrs.get("kind")) != "fdi_cooperative":
        return False
    return any(hasattr(g, "items") and "fdi_fault" in g.items
               for g in root.get("simulation").items.values())


def plot_fdi(artifact: Artifact, out_dir: Path, save) -> list[Path]:
    """``<name>_fdi.png`` (module docstring) when the artifact has FDI runs; ``save(fig, path)``
    writes a figure."""
    if not has_fdi_runs(artifact):
        return []
    from runtime.stored import robot_from_group
    from synth.plot import stored_runs

    plant = robot_from_group(artifact.root.get("simulation/plant"))
    groups = {name: g for name, g in sorted(artifact.root.get("simulation").items.items())
              if hasattr(g, "items") and "fdi_fault" in g.items}
    runs = stored_runs(artifact)
    name = str(artifact.attrs["name"])
    out_dir.mkdir(parents=True, exist_ok=True)
    return [save(fdi_figure(plant, groups, runs, name), out_dir / f"{name}_fdi.png")]


def fdi_figure(plant, groups: dict, runs: dict, title: str):
    """The figure of :func:`plot_fdi`: one column per case, rows load position, orientation,
    squeeze and residuals."""
    from synth.plot_layout import Margins, figure

    fig, axes = figure(4, len(groups), (max(5.5 * len(groups), 7.0), 10.5),
                       Margins(0.95, 0.2, 0.6, 0.7, wgap=1.05, hgap=0.25), squeeze=False, sharex="col")
    styles = {"fault": ("k", "-", "fault"), "detection": ("C3", "--", "detected"),
              "isolation": ("C2", ":", "isolated"), "reconfiguration": ("C4", "-.", "reconfigured")}
    for col, (case, g) in enumerate(groups.items()):
        items = g.items
        t, q, qd = items["t"], items["q"], items["qd"]
        tau = items["tau"] + items.get("holding_torque", np.zeros_like(items["tau"]))
        pose = np.array([plant.load_pose(x) for x in q])
        desired = np.column_stack([items[f"load_ref_{c}"] for c in ("x", "y", "phi")]) \
            if "load_ref_x" in items else None
        squeeze = np.array([plant.squeeze(x, plant.end_effector_forces(x, v, u)).squeeze[0]
                            for x, v, u in zip(q, qd, tau)])
        ax_p, ax_a, ax_s, ax_r = axes[:, col]
        for j, label in enumerate(("$x_o$", "$y_o$")):
            line, = ax_p.plot(t, pose[:, j], label=label)
            if desired is not None:
                ax_p.plot(t, desired[:, j], ":", color=line.get_color(), lw=1.0)
        ax_a.plot(t, np.rad2deg(pose[:, 2]), label=r"$\phi_o$")
        if desired is not None:
            ax_a.plot(t, np.rad2deg(desired[:, 2]), ":", color="0.3", lw=1.0, label="desired")
        for j, label in enumerate(("$f_x$ (N)", "$f_y$ (N)", r"$\eta$ (N m)")):
            ax_s.plot(t, squeeze[:, j], label=label)
        n = q.shape[1]
        for j in range(n):
            ax_r.plot(t, items[f"residual{j + 1}"], lw=0.8, label=f"$r_{j + 1}$")
        marks = fdi_marks(t, items, runs[case].events)
        for key, (color, style, label) in styles.items():
            when = getattr(marks, key)
            if np.isfinite(when):
                for ax in (ax_p, ax_a, ax_s, ax_r):
                    ax.axvline(when, color=color, ls=style, lw=0.9,
                               label=f"{label} {when:.2f} s" if ax is ax_p else None)
        ax_p.set_title(f"{case} (dotted: desired)", fontsize=10)
        ax_p.set_ylabel("load position (m)")
        ax_a.set_ylabel("orientation (deg)")
        ax_s.set_ylabel("squeeze, arm A block (N, N m)")
        ax_r.set_ylabel("residual (rad/s)")
        ax_r.set_xlabel("t (s)")
        for ax in (ax_p, ax_a, ax_s, ax_r):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6, loc="best", ncol=2)
    fig.suptitle(f"{title}: load, squeeze and residuals with the FDI times (Figs. 8.3–8.6)",
                 fontsize=11)
    return fig
