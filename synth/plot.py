"""PNG plots: S and T against the inverse weights (as Fig. 2.6) and simulated runs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend first: no display on build machines)
import numpy as np  # noqa: E402

from runtime.artifact import Artifact, Group  # noqa: E402
from runtime.events import Event  # noqa: E402


def plot_artifact(artifact: Artifact, out_dir: Path) -> list[Path]:
    """Every plot the artifact has data for; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    name = str(artifact.attrs["name"])
    written = []
    cert = artifact.root.get("certificate")
    if "S_sigma" in cert.items:
        written.append(plot_sensitivities(cert, out_dir / f"{name}_sensitivity.png", name))
    if artifact.root.has("simulation"):
        cases = {k: v for k, v in artifact.root.get("simulation").items.items()
                 if isinstance(v, Group) and "t" in v.items}
        if cases:
            path = out_dir / f"{name}_simulation.png"
            plot_runs({k: _StoredRun(v) for k, v in sorted(cases.items())}, path, name)
            written.append(path)
    return written


def plot_sensitivities(cert: Group, path: Path, title: str) -> Path:
    w = cert.items["frequency"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, sig, inv, label, wlabel in ((axes[0], "S_sigma", "We_inv", r"$\bar\sigma(S)$", r"$|W_e^{-1}|$"),
                                        (axes[1], "T_sigma", "Wdelta_inv", r"$\bar\sigma(T)$", r"$|W_\Delta^{-1}|$")):
        ax.semilogx(w, 20 * np.log10(cert.items[sig]), "k", label=label)
        ax.semilogx(w, 20 * np.log10(cert.items[inv]), "k--", label=wlabel)
        ax.set_xlabel("ω (rad/s)")
        ax.set_ylabel("dB")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    axes[0].set_title(f"{title}: sensitivity (2.12)")
    axes[1].set_title("complementary sensitivity (2.13)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


class _StoredRun:
    """A stored simulation case with the attribute names of runtime.sim.Result."""

    def __init__(self, group: Group):
        self.t, self.q, self.q_ref, self.tau = (group.items[k] for k in ("t", "q", "q_ref", "tau"))
        events = group.items.get("events")
        self.events = () if events is None else tuple(
            Event(float(t), str(what), int(joint)) for t, what, joint in
            zip(events.items["time"], events.items["what"], events.items["joint"]))


def _event_label(event) -> str:
    """``t_f`` for a fault (as the book's figures), else the event's name, with the joint."""
    name = "t_f" if event.what.startswith("fault") else event.what.replace("_", " ")
    return f"{name} (joint {event.joint + 1})" if event.joint >= 0 else name


def plot_runs(results: dict, path, title: str) -> Path:
    """Joint positions (with references) and torques against time, one column per case, with
    the run's events (faults as t_f, brakes, mode jumps) marked."""
    fig, axes = plt.subplots(2, len(results), figsize=(5 * len(results), 6), squeeze=False)
    for col, (name, r) in enumerate(results.items()):
        for j in range(r.q.shape[1]):
            line, = axes[0, col].plot(r.t, np.rad2deg(r.q[:, j]), label=rf"$q_{j + 1}$")
            axes[0, col].plot(r.t, np.rad2deg(r.q_ref[:, j]), "--", color=line.get_color(), lw=0.8)
            axes[1, col].plot(r.t, r.tau[:, j], label=rf"$\tau_{j + 1}$")
        for event in r.events:
            for ax in axes[:, col]:
                ax.axvline(event.time, color="0.3", ls=":", lw=1.0)
            axes[0, col].annotate(_event_label(event), (event.time, 1.0), xycoords=("data", "axes fraction"),
                                  xytext=(3, -12), textcoords="offset points", fontsize=8)
        axes[0, col].set_title(f"{title}: {name.replace('_', ' ')}")
        axes[0, col].set_ylabel("joint position (deg)")
        axes[1, col].set_ylabel("torque (N m)")
        axes[1, col].set_xlabel("t (s)")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
