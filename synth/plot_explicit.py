"""PNG plots of explicit-plant designs: the closed loop's frequency response against γ, and the
simulated responses (exogenous inputs, performance outputs, control, parameter trajectory)."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from runtime.artifact import Artifact, Group
from runtime.explicit_sim import ExplicitResult
from runtime.layouts import LAYOUTS
from synth.lti import StateSpace, lft
from synth.plant import Plant
from synth.plot_layout import Margins, figure, plot_line, save  # noqa: F401  (synth.explicit_runs takes save here)

#: Points of the frequency grid, and decades beyond the slowest and fastest closed-loop pole.
FREQUENCY_POINTS, FREQUENCY_MARGIN = 2000, 2.0


def has_closed_loop(artifact: Artifact) -> bool:
    """Whether the artifact is an ``hinf``/``h2`` design of an explicit plant (no robot)."""
    return artifact.kind in ("hinf", "h2") and not artifact.root.has("problem/computed_torque")


def _stored(artifact: Artifact):
    layout = LAYOUTS[artifact.kind]
    P = Plant(*(layout.array(artifact, f"problem/P/{m}") for m in "ABCD"),
              int(layout.attr(artifact, "problem/P", "nmeas")), int(layout.attr(artifact, "problem/P", "ncon")))
    K, Kd = (StateSpace(*(layout.array(artifact, f"solution/{g}/{m}") for m in "ABCD")) for g in ("K", "Kd"))
    return P, K, Kd, float(layout.attr(artifact, "solution/Kd", "dt"))


def zoh(P: Plant, h: float) -> Plant:
    """P discretized with its inputs held over h: A_d, B_d from expm([[A, B], [0, 0]] h)."""
    nx, ni = P.B.shape
    M = np.zeros((nx + ni, nx + ni))
    M[:nx] = np.hstack([P.A, P.B])
    E = sla.expm(M * h)
    return Plant(E[:nx, :nx], E[:nx, nx:], P.C, P.D, P.nmeas, P.ncon)


def frequency_grid(closed: StateSpace) -> np.ndarray:
    """ω (rad/s), log-spaced ``FREQUENCY_MARGIN`` decades beyond the closed-loop poles."""
    mags = np.abs(np.linalg.eigvals(closed.A)) if closed.n_states else np.array([1.0])
    mags = mags[mags > 0] if np.any(mags > 0) else np.array([1.0])
    low = np.floor(np.log10(mags.min())) - FREQUENCY_MARGIN
    high = np.ceil(np.log10(mags.max())) + FREQUENCY_MARGIN
    return np.logspace(low, high, FREQUENCY_POINTS)


def closed_loop_sigma(artifact: Artifact) -> dict:
    """σ̄(T_zw(jω)) of the continuous loop F_l(P, K), and σ̄ of the sampled loop (P discretized
    by ZOH at the control period h, closed with the controller Kd the runtime runs) at
    e^{jωh} up to the Nyquist frequency π/h; with γ (and γ_bound for ``hinf``)."""
    P, K, Kd, h = _stored(artifact)
    closed = lft(P, K)
    w = frequency_grid(closed)
    sigma = np.linalg.norm(closed.evaluate(1j * w), ord=2, axis=(-2, -1))
    sampled = lft(zoh(P, h), Kd)
    wd = w[w < np.pi / h]
    sigma_d = np.linalg.norm(sampled.evaluate(np.exp(1j * wd * h)), ord=2, axis=(-2, -1))
    attrs = artifact.root.get("solution").attrs
    return {"w": w, "sigma": sigma, "w_sampled": wd, "sigma_sampled": sigma_d, "h": h,
            "gamma": float(attrs["gamma"]),
            "gamma_bound": float(attrs["gamma_bound"]) if "gamma_bound" in attrs else None}


def frequency_figure(artifact: Artifact, title: str):
    """σ̄(T_zw) of the continuous and the sampled closed loop against the achieved γ (and the
    γ the controller was built for), ``title`` on the panel."""
    r = closed_loop_sigma(artifact)
    fig, ax = figure(1, 1, (7.5, 4.4), Margins(0.8, 0.2, 0.62, 0.4))
    ax.semilogx(r["w"], 20 * np.log10(r["sigma"]), "k", label=r"$\bar\sigma(T_{zw}(j\omega))$, continuous K")
    ax.semilogx(r["w_sampled"], 20 * np.log10(r["sigma_sampled"]), color="tab:blue", ls="--",
                label=rf"sampled loop, $K_d$ at h = {r['h']:g} s")
    ax.axhline(20 * np.log10(r["gamma"]), color="tab:red", lw=1.0, label=rf"$\gamma$ = {r['gamma']:.4g}")
    if r["gamma_bound"] is not None:
        ax.axhline(20 * np.log10(r["gamma_bound"]), color="tab:red", ls=":", lw=1.0,
                   label=rf"built for $\gamma$ = {r['gamma_bound']:.4g}")
    ax.axvline(np.pi / r["h"], color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("ω (rad/s)")
    ax.set_ylabel("dB")
    ax.grid(True, which="major", alpha=0.4)
    ax.grid(True, which="minor", alpha=0.12)
    ax.legend(fontsize=8)
    ax.set_title(f"{title}: closed-loop frequency response w → z against γ", fontsize=10)
    return fig


def _case_title(name: str, indexes: dict) -> str:
    parts = [f"peak ‖z‖ = {indexes['z_peak']:.4g}", rf"$\|z\|_2$ = {indexes['z_L2']:.4g}"]
    if "energy_gain" in indexes:
        parts.append(rf"$\|z\|_2/\|w\|_2$ = {indexes['energy_gain']:.4g}")
    return name.replace("_", " ") + "\n" + ",  ".join(parts)


def explicit_runs_figure(runs: dict, title: str):
    """One column per case: the exogenous inputs w, the performance outputs z, the control u
    and, for an LPV plant, the parameter trajectory ρ(t); ``title`` on every column."""
    scheduled = any(r.rho.shape[1] for r in runs.values())
    rows = ["w", "z", "u"] + (["rho"] if scheduled else [])
    labels = {"w": "exogenous input w", "z": "performance output z", "u": "control u",
              "rho": r"scheduling parameter $\rho$"}
    ncol = len(runs)
    fig, axes = figure(len(rows), ncol, (max(4.6 * ncol, 7.0), 2.4 * len(rows) + 0.8),
                       Margins(1.1, 0.2, 0.6, 0.9, wgap=0.75, hgap=0.25), squeeze=False, sharex="col")
    for col, (name, r) in enumerate(runs.items()):
        for row, key in enumerate(rows):
            ax = axes[row, col]
            data = getattr(r, key)
            symbol = r"\rho" if key == "rho" else key
            for j in range(data.shape[1]):
                plot_line(ax, r.t, data[:, j], lw=1.0, label=rf"${symbol}_{{{j + 1}}}$")
            if not data.shape[1] or (key == "w" and not np.any(data)):
                ax.text(0.5, 0.5, f"no {key} in this case", transform=ax.transAxes, ha="center",
                        va="center", fontsize=9, color="0.4")
            ax.grid(True, alpha=0.3)
            if 0 < data.shape[1] <= 8 and (key != "w" or np.any(data)):
                ax.legend(fontsize=7, loc="best", ncol=2)
            if col == 0:
                ax.set_ylabel(labels[key], fontsize=9)
        axes[0, col].set_title(f"{title}: {_case_title(name, r.indexes)}", fontsize=9)
        axes[-1, col].set_xlabel("t (s)")
    fig.suptitle(f"{title}: simulated responses", fontsize=12)
    return fig


def stored_explicit_runs(artifact: Artifact) -> dict:
    """The stored cases of an explicit plant's simulation as :class:`ExplicitResult`, by name."""
    runs = {}
    for name, case in sorted(artifact.root.get("simulation").items.items()):
        if not (isinstance(case, Group) and "z" in case.items):
            continue
        i = case.items
        none = np.zeros((i["t"].size, 0))
        runs[name] = ExplicitResult(i["t"], i["x"], i["w"], i["u"], i["m"], i["z"],
                                    i.get("rho", none), i.get("rho_dot", none),
                                    {k: float(v) for k, v in case.attrs.items() if np.ndim(v) == 0})
    return runs
