"""Kind ``cooperative_neural``: neural-network adaptive nonlinear H∞ control of two cooperative
arms with the squeeze-force error in the index (Sect. 9.6, Eqs. 9.24–9.34), fully actuated
(torque map 9.7) or with passive joints (9.12, squeeze constraints 9.44), on the load path of
Sect. 9.8 (an arc of circle, ``runtime.laws.cooperative_path.ArcPath``).

There is nothing to optimize: the design is the gains.  The "solution" is the attenuation
certificate of the theorem of Sect. 9.6: K_i = P_i + I/(4γ²) with P_i > 0 (item 2, and the
bound s ᵀτ_d ≤ sᵀs/(4γ²) + γ²τ_dᵀτ_d of (9.38)–(9.39)), i.e. γ > γ_min = 1/(2 sqrt(min K)),
with P = K − I/(4γ²) stored.  The certificate adds the positivity of Λ_o, Λ_f, η, ρ, S, Θ(0)
in Ω_0 = {ΘᵀΘ ≤ M}, Q of (9.32) ⪰ 0 (Ψ = LᵀPL, L = [B E_2]) at the probe states, the law on
the constrained closed chain (``certify_law``: the commanded load acceleration realized,
the projected error system Bᵀ(M_θ ṡ + C_θ s + τ_v − F_0) = 0 of (9.27), the squeeze torques
exact, zero passive torque), Bᵀ W̄ᵀ h̃_os = 0 (the cancellation of the squeeze cross terms
in the proof) and the skew symmetry of Ṁ̄ − 2C̄.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.laws.cooperative_neural import CooperativeNeuralLaw, NeuralGains, theta_model
from runtime.laws.cooperative_robust import load_space_model
from runtime.layouts import LAYOUTS
from runtime.robots.closed_chain import K
from synth.problems.cooperative_reduced import (CHECK_RTOL, SKEW_RTOL, ArcSetup,
                                                certify_law, controlled_names,
                                                load_setup, probe_states, read_setup,
                                                reduced_indexes, skew_residual, store_setup)
from synth.errors import GammaRangeError
from synth.spec import Spec
from synth.verify import Certificate

#: Probe Θ entries and filter state e_f of the law check (Θ_k,i = PROBE_THETA sin(j), j its index).
PROBE_THETA = 0.05
PROBE_FILTER = 0.01
#: Probe squeeze error Γ_s^d − Γ_s (N, N, N m) of the law check.
PROBE_SQUEEZE_ERROR = np.array([0.4, -0.25, 0.02])


@dataclass(frozen=True)
class CooperativeNeuralProblem:
    """The setup, the gains of (9.25)–(9.34), Θ(0) and the attenuation level γ to certify."""

    setup: ArcSetup
    gains: NeuralGains
    theta0: np.ndarray
    gamma: float

    @property
    def simulation(self):
        return self.setup.simulation

    def law(self) -> CooperativeNeuralLaw:
        s = self.setup
        return CooperativeNeuralLaw(s.chain, s.passive, s.path(), s.dt, s.setpoint, s.free,
                                    self.gains, s.elbows, self.theta0)


@dataclass(frozen=True)
class NeuralCertificate:
    """γ, γ_min = 1/(2 sqrt(min K)) and P = K − I/(4γ²) (diagonal) of item 2 of the theorem."""

    gamma: float
    gamma_min: float
    P: np.ndarray


def read_cooperative_neural(spec: Spec) -> CooperativeNeuralProblem:
    """Spec schema of ``cooperative_neural`` (``docs/specs.md``): the setup of
    ``synth.problems.cooperative_reduced`` (with K_i = 0: the squeeze feedback is ρ/η), ``arc``
    (``center``, ``radius``) and ``network`` (``Lambda_o``, ``Lambda_f``, ``eta``, ``rho``,
    ``K``, ``S``, ``M_theta``, ``delta``, ``vsc_gain``, ``biases``, optional ``theta0``,
    ``gamma``, optional ``boundary_layer``)."""
    root = spec.root
    setup = read_setup(root)
    if np.any(setup.Ki != 0):
        raise root.error("control.squeeze.Ki must be 0: the neural law's squeeze feedback is "
                         "(rho/eta) of (9.34)", "control", "Ki: [0, 0, 0]")
    if not isinstance(setup, ArcSetup):
        raise root.error("no arc: the neural design follows the arc of Sect. 9.8", "arc",
                         "arc: {center: [x, y], radius: r} (m)")
    net = root.section("network")
    n, size = setup.chain.n, K * (setup.chain.m + 1)
    positive = dict(min=0.0, strict_min=True)
    values = dict(Lambda_o=net.vector("Lambda_o", K, unit="1/s", **positive),
                  Lambda_f=net.vector("Lambda_f", n, unit="1/N", **positive),
                  eta=net.number("eta", unit="1/s", **positive),
                  rho=net.number("rho", **positive),
                  K=net.vector("K", size, unit="SI", **positive),
                  S=net.number("S", **positive),
                  M_theta=net.number("M_theta", **positive),
                  delta=net.number("delta", **positive),
                  vsc_gain=net.number("vsc_gain", 2.0, min=0.0),
                  biases=net.vector("biases", None),
                  boundary_layer=net.number("boundary_layer", 0.0, min=0.0, unit="m/s, rad/s"))
    gains = NeuralGains(**values)
    neurons = gains.biases.size
    theta0 = net.vector("theta0", size * neurons, np.zeros(size * neurons))
    if theta0 @ theta0 > gains.M_theta:
        raise net.error(f"theta0 lies outside Omega_0: theta0'theta0 = {theta0 @ theta0:.4g} > "
                        f"M_theta = {gains.M_theta:.4g}", "theta0")
    gamma = net.number("gamma", unit="", **positive)
    net.finish()
    root.finish()
    return CooperativeNeuralProblem(setup, gains, theta0, gamma)


def solve_cooperative_neural(problem: CooperativeNeuralProblem) -> NeuralCertificate:
    """γ_min and P of item 2 of the theorem of Sect. 9.6 (module docstring).

    Raises
    ------
    GammaRangeError
        If γ ≤ γ_min: no P > 0 gives K_i = P_i + I/(4γ²).
    """
    K_diag = problem.gains.K
    gamma, gamma_min = problem.gamma, 0.5 / float(np.sqrt(K_diag.min()))
    if not gamma > gamma_min:
        raise GammaRangeError(f"network.gamma = {gamma:g} is not above gamma_min = 1/(2 sqrt(min K)) "
                              f"= {gamma_min:.4g}: K = P + I/(4 gamma^2) needs P > 0 (Sect. 9.6)")
    return NeuralCertificate(gamma, gamma_min, K_diag - 0.25 / gamma**2)


def _probe_theta(size: int) -> np.ndarray:
    return PROBE_THETA * np.sin(np.arange(size))


def neural_error_residual(law: CooperativeNeuralLaw):
    """The residual of the projected error system (9.27) for a realized acceleration:
    Bᵀ(M_θ ṡ + C_θ s + τ_v − F_0) with ṡ = q̇_r − Ḃ ẋ_o − B ẍ_o, relative to Bᵀ M_θ ṡ."""
    def residual(model, error, rate_error, desired, acceleration) -> float:
        tm = theta_model(law.chain, law.q, law.qd, model)
        out = law.motion.last
        s_dot = out.q_r_dot - tm.B_dot @ model.rate - tm.B @ acceleration
        F0 = tm.mass @ out.q_r_dot + tm.coriolis @ out.q_r + tm.gravity
        inertial = tm.B.T @ tm.mass @ s_dot
        r = inertial + tm.B.T @ (tm.coriolis @ out.s + out.tau_v - F0)
        return float(np.abs(r).max() / max(1.0, np.abs(inertial).max(), np.abs(out.wrench).max()))
    return residual


def _index_checks(problem: CooperativeNeuralProblem, solution: NeuralCertificate) -> tuple[float, float]:
    """(max |Bᵀ W̄ᵀ h̃_os| / |W̄ᵀ h̃_os| of the law's squeeze-error force, min eigenvalue of Q
    (9.32) relative to its largest) at the probe states."""
    setup, gains = problem.setup, problem.gains
    law = problem.law()
    motion = law.bind(_probe_theta(law.theta0.size), np.full(setup.chain.n, PROBE_FILTER),
                      PROBE_SQUEEZE_ERROR)
    cross, q_min = 0.0, np.inf
    lam = np.diag(np.concatenate([gains.Lambda_o, gains.Lambda_f]))
    E2 = np.vstack([np.zeros((K, setup.chain.n)), np.eye(setup.chain.n)])
    for state in probe_states(setup):
        law.terms(state.time, state.q, state.qd, np.zeros(int((~setup.free).sum())))
        force = motion.last.squeeze_force                                         # W̄ᵀ h̃_os
        B = theta_model(setup.chain, state.q, state.qd,
                        load_space_model(setup.chain, state.q, state.qd)).B
        cross = max(cross, float(np.abs(B.T @ force).max() / max(1e-300, np.abs(force).max())))
        L = np.hstack([B, E2])
        Psi = L.T @ np.diag(solution.P) @ L
        Q = np.block([[lam @ Psi @ lam, lam @ Psi], [Psi @ lam, Psi]])
        eig = np.linalg.eigvalsh(0.5 * (Q + Q.T))
        q_min = min(q_min, float(eig[0] / eig[-1]))
    return cross, q_min


def certify_cooperative_neural(problem: CooperativeNeuralProblem,
                               solution: NeuralCertificate) -> Certificate:
    """The checks of the module docstring."""
    cert = Certificate()
    gains, setup = problem.gains, problem.setup
    cert.figures.update(gamma=solution.gamma, gamma_min=solution.gamma_min,
                        P_min=float(solution.P.min()))
    cert.checks["gamma_attained"] = solution.P.min() > 0 and solution.gamma > solution.gamma_min
    cert.checks["P_matches_K"] = bool(np.allclose(solution.P + 0.25 / solution.gamma**2, gains.K,
                                                  rtol=1e-12, atol=0.0))
    cert.checks["gains_positive"] = bool(min(gains.Lambda_o.min(), gains.Lambda_f.min(), gains.eta,
                                             gains.rho, gains.S, gains.K.min()) > 0)
    cert.checks["theta0_in_omega0"] = float(problem.theta0 @ problem.theta0) <= gains.M_theta
    cross, q_min = _index_checks(problem, solution)
    cert.figures["squeeze_cross_residual"] = cross
    cert.figures["Q_min_eig_ratio"] = q_min
    cert.checks["squeeze_cross_terms_cancel"] = cross <= CHECK_RTOL
    cert.checks["Q_positive_semidefinite"] = q_min >= -CHECK_RTOL
    law = problem.law()
    size = law.theta0.size
    law.bind(_probe_theta(size), np.full(setup.chain.n, PROBE_FILTER), PROBE_SQUEEZE_ERROR)
    certify_law(setup, law, cert, neural_error_residual(law))
    cert.figures["skew_residual"] = skew_residual(setup)
    cert.checks["coriolis_skew_symmetric"] = cert.figures["skew_residual"] <= SKEW_RTOL
    return cert


_NETWORK_ARRAYS = ("Lambda_o", "Lambda_f", "K", "biases")
_NETWORK_ATTRS = ("eta", "rho", "S", "M_theta", "delta", "vsc_gain")


def store_cooperative_neural(problem: CooperativeNeuralProblem, solution: NeuralCertificate,
                             root: Group) -> None:
    """The setup, the arc, the gains and Θ(0) (the boundary layer if there is one), and γ,
    γ_min, P."""
    p = store_setup(problem.setup, root)
    g = problem.gains
    p.items["network"] = Group({name: float(getattr(g, name)) for name in _NETWORK_ATTRS},
                               {**{name: getattr(g, name) for name in _NETWORK_ARRAYS},
                                "theta0": problem.theta0})
    if g.boundary_layer > 0:
        p.items["network"].items["boundary_layer"] = Group({"width": float(g.boundary_layer)})
    root.items["solution"] = Group({"gamma": solution.gamma, "gamma_min": solution.gamma_min},
                                   {"P": solution.P})


def load_cooperative_neural(artifact: Artifact) -> tuple[CooperativeNeuralProblem, NeuralCertificate]:
    """Problem and solution back from a ``cooperative_neural`` artifact."""
    layout = LAYOUTS["cooperative_neural"]
    layout.check(artifact.root)
    setup = load_setup(artifact, layout)
    n = "problem/network"
    layer = f"{n}/boundary_layer"
    gains = NeuralGains(**{name: layout.array(artifact, f"{n}/{name}") for name in _NETWORK_ARRAYS},
                        **{name: float(layout.attr(artifact, n, name)) for name in _NETWORK_ATTRS},
                        boundary_layer=float(layout.attr(artifact, layer, "width"))
                        if artifact.root.has(layer) else 0.0)
    solution = NeuralCertificate(float(layout.attr(artifact, "solution", "gamma")),
                                 float(layout.attr(artifact, "solution", "gamma_min")),
                                 layout.array(artifact, "solution/P"))
    return (CooperativeNeuralProblem(setup, gains, layout.array(artifact, f"{n}/theta0"),
                                     solution.gamma), solution)


def summary_cooperative_neural(problem: CooperativeNeuralProblem, solution: NeuralCertificate,
                               cert: Certificate) -> str:
    f = cert.figures
    return (f"cooperative neural adaptive H-inf {problem.setup.configuration}: gamma = "
            f"{solution.gamma:.4g} (gamma_min {solution.gamma_min:.4g}), "
            f"{problem.theta0.size} output weights; load acceleration residual "
            f"{f['acceleration_residual']:.1e}; squeeze controlled "
            f"{controlled_names(problem.setup) or 'none'}")


def indexes_cooperative_neural(problem, solution, plant, result) -> dict:
    """The indexes of Tables 9.5–9.6 (``reduced_indexes`` along the arc)."""
    return reduced_indexes(problem.setup, plant, result)
