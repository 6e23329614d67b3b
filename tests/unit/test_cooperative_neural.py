"""Kind ``cooperative_neural`` (Sects. 9.6, 9.8): the law's torques on the constrained chain,
the update law (9.33) and filter (9.25) against an independent evaluation, the arc path
against finite differences, tracking floors on the book's arc, refusals."""

from pathlib import Path

import numpy as np
import pytest
import yaml

import runtime
from runtime.errors import ArtifactError
from runtime.laws.cooperative_neural import CooperativeNeuralLaw
from runtime.laws.cooperative_path import ArcPath
from runtime.sim import run
from synth.errors import GammaRangeError, SpecError
from synth.kinds import KINDS
from synth.problems.cooperative_hybrid import load_series
from tests.unit.kind_spec_helpers import built, read, rewritten, set_item, with_changes

ROOT = Path(__file__).resolve().parents[2]
FULL = yaml.safe_load((ROOT / "specs" / "ch9_neural_arc_full.yaml").read_text())
PASSIVE = yaml.safe_load((ROOT / "specs" / "ch9_neural_arc_passive.yaml").read_text())
#: The smallest spec of the kind (no simulation), for the registry test.
SMALL_NEURAL = with_changes(PASSIVE, (("name",), "small_cooperative_neural"), (("simulation",), None))


def _state(problem, t, rng):
    """A chain state on the manifold off the arc at time t."""
    chain, elbows = problem.setup.chain, problem.setup.elbows
    pose, rate, _ = problem.setup.path()(t)
    q = chain.configuration(pose + rng.normal(scale=[3e-3, 3e-3, 2e-2]), elbows)
    qd, _ = chain.joint_motion(q, rate + rng.normal(scale=[1e-2, 1e-2, 5e-2]), np.zeros(3))
    return q, qd


@pytest.mark.parametrize("data", [FULL, PASSIVE], ids=["full", "passive"])
def test_torques_give_the_commanded_load_acceleration(data):
    """Lagrange-multiplier dynamics of the closed chain under the law's torques: the load
    acceleration equals M̄⁻¹(Bᵀτ_v − C̄ẋ_o − ḡ) to 1e-8 and M̄ ẍ_o + C̄ ẋ_o + ḡ = Bᵀ τ_v, with
    random Θ, e_f and squeeze errors; passive joints get exactly zero torque."""
    problem = read(with_changes(data, (("simulation",), None)))
    law, chain, rng = problem.law(), problem.setup.chain, np.random.default_rng(4)
    for t in (0.0, 0.7, 1.6, 2.9):
        q, qd = _state(problem, t, rng)
        motion = law.bind(rng.normal(scale=0.1, size=law.theta0.size), rng.normal(scale=0.02, size=6),
                          rng.normal(scale=0.5, size=3))
        terms = law.terms(t, q, qd, rng.normal(size=int((~problem.setup.free).sum())))
        realized = chain.constrained_motion(q, qd, terms.total).load_acceleration
        scale = np.abs(terms.load_acceleration).max()
        assert np.abs(realized - terms.load_acceleration).max() < 1e-8 * max(1.0, scale)
        assert np.abs(terms.wrench - motion.last.wrench).max() == 0.0
        assert np.all(terms.total[problem.setup.passive] == 0.0)


@pytest.mark.parametrize("width", [0.0, 0.004], ids=["sgn", "boundary_layer"])
def test_update_law_and_filter_against_an_independent_evaluation(width):
    """(9.33), (9.25) and s of (9.26) rebuilt from scratch: Ξ as the explicit 9 × 63 block
    matrix of ζ_k = tanh(Σ x_e + m_i), D_blkᵀ from the arms' Jacobians, E from h_os's
    definition, and s = B(Λ_o e_o + ė_o) − η E_2 e_f (the second form of (9.26)); inside the
    region and on its boundary (the projection's second branch); the book's sgn(s) and the
    boundary layer sat(s/φ) (φ = 4e-3 puts some of this state's |s_i| inside the layer)."""
    problem = read(with_changes(FULL, (("simulation",), None), (("network", "boundary_layer"), width)))
    law, chain, g = problem.law(), problem.setup.chain, problem.gains
    rng = np.random.default_rng(7)
    t = 1.2
    q, qd = _state(problem, t, rng)
    e_f, error = rng.normal(scale=0.02, size=6), rng.normal(scale=0.5, size=3)
    pose, rate, _ = problem.setup.path()(t)
    kin = chain.arm_kinematics(q)
    x_o, xd_o = np.mean([k.pose for k in kin], axis=0), np.mean(
        [k.jacobian @ qd[3 * i:3 * i + 3] for i, k in enumerate(kin)], axis=0)
    B = np.vstack([np.eye(3)] + [np.linalg.inv(k.jacobian) for k in kin])
    E2 = np.vstack([np.zeros((3, 6)), np.eye(6)])
    e_o, de_o = pose - x_o, rate - xd_o
    s_ref = B @ (g.Lambda_o * e_o + de_o) - g.eta * E2 @ e_f
    # h̃_os = [Γ; −Γ] for two arms; joint torques of h: D_blkᵀ h
    D_blk_T = np.zeros((6, 6))
    D_blk_T[:3, :3], D_blk_T[3:, 3:] = kin[0].jacobian.T, kin[1].jacobian.T
    filter_ref = -g.eta * e_f + g.Lambda_f * (D_blk_T @ np.concatenate([error, -error]))
    for radius2 in (0.5 * g.M_theta, g.M_theta + 0.5 * g.delta):
        theta = rng.normal(size=63)
        theta *= np.sqrt(radius2 / (theta @ theta))
        motion = law.bind(theta, e_f, error)
        law.terms(t, q, qd, np.zeros(3))
        out = motion.last
        assert np.abs(out.s - s_ref).max() < 1e-12
        assert np.abs(out.filter_rate - filter_ref).max() < 1e-12
        x_e = np.concatenate([x_o, xd_o, out.q_r, out.q_r_dot])
        zeta = np.tanh(x_e.sum() + g.biases)
        Xi = np.zeros((9, 63))
        for k in range(9):
            Xi[k, 7 * k:7 * k + 7] = zeta
        phi = Xi.T @ s_ref / g.S
        norm2 = theta @ theta
        if norm2 > g.M_theta and theta @ phi > 0:
            phi = phi - (norm2 - g.M_theta) * (theta @ phi) / (g.delta * norm2) * theta
        assert np.abs(out.theta_rate - phi).max() < 1e-12 * max(1.0, np.abs(phi).max())
        # τ_v of (9.34): F_0 of the θ-space model assembled here from the arms' own terms
        M = np.zeros((9, 9))
        C = np.zeros((9, 9))
        M[:3, :3] = np.diag([chain.load.mass, chain.load.mass, chain.load.inertia])
        F0 = np.zeros(9)
        for i, arm in enumerate(chain.arms):
            r, qi, qdi = slice(3 + 3 * i, 6 + 3 * i), q[3 * i:3 * i + 3], qd[3 * i:3 * i + 3]
            M[r, r], C[r, r] = arm.mass_matrix(qi), arm.coriolis_matrix(qi, qdi)
            F0[r] = arm.friction_torque(qdi) + arm.gravity_torque(qi)
        F0 += M @ out.q_r_dot + C @ out.q_r
        bound = g.vsc_gain * np.sqrt(e_o @ e_o + de_o @ de_o)
        inside = np.abs(s_ref) < width
        if width:
            assert 0 < inside.sum() < 9
        switch = np.where(inside, s_ref / (width or 1.0), np.sign(s_ref))
        tau_v = F0 + g.K * s_ref + Xi @ theta + bound * switch
        assert np.abs(out.tau_v - tau_v).max() < 1e-12 * max(1.0, np.abs(tau_v).max())


def test_arc_path_lies_on_the_circle_and_its_rates_are_the_derivatives():
    path = ArcPath([0.10, 0.30, 0.0], [0.38, 0.30, 0.0], 3.0, [0.24, 0.08], 0.26)
    h = 1e-5
    for t in (0.3, 1.5, 2.6):
        pose, rate, accel = path(t)
        assert abs(np.hypot(pose[0] - 0.24, pose[1] - 0.08) - 0.26) < 1e-14
        plus, minus = path(t + h), path(t - h)
        assert np.abs((plus[0] - minus[0]) / (2 * h) - rate).max() < 1e-8
        assert np.abs((plus[1] - minus[1]) / (2 * h) - accel).max() < 1e-6
    assert np.allclose(path(3.0)[0], [0.38, 0.08 + np.sqrt(0.26**2 - 0.14**2), 0.0])
    assert np.all(path(3.5)[1] == 0.0)


@pytest.mark.parametrize("data", [FULL, PASSIVE], ids=["full", "passive"])
def test_spec_tracks_the_arc_under_the_book_disturbance(data):
    """The first 1.5 s (up to the disturbance peak) of the Sect. 9.8 specs: the load error
    never above the 0.911 mm initial offset of x_o(0) from the arc, below 0.45 mm at 1.5 s
    (it decays at about Λ_o), orientation within 0.1 deg, the chain closed to 1e-9 m,
    passive joints torque-free, Θ inside its region."""
    problem = read(with_changes(data, (("simulation", "duration"), 1.5)))
    kind = KINDS["cooperative_neural"]
    solution = kind.solve(problem)
    law = problem.law()
    (_, scenario), = problem.simulation.cases
    result = run(law, problem.simulation.plant, scenario)
    idx = kind.indexes(problem, solution, problem.simulation.plant, result)
    assert idx["max_position_error_m"] < 0.912e-3
    assert idx["max_orientation_error_deg"] < 0.1
    assert idx["max_closure_error"] < 1e-9
    assert np.all(result.tau[:, problem.setup.passive] == 0.0)
    theta = law._state[:law.theta0.size]
    assert 0.0 < theta @ theta <= problem.gains.M_theta + problem.gains.delta
    pose = np.mean([p.pose for p in problem.simulation.plant.arm_kinematics(result.q[-1])], axis=0)
    assert np.hypot(*(pose - problem.setup.path()(result.t[-1])[0])[:2]) < 0.45e-3


@pytest.mark.parametrize("change, match", [
    ((("control", "squeeze", "Ki"), [0.9, 0.9, 0.0]), "Ki must be 0"),
    ((("arc", "radius"), 0.20), "not on the upper half"),
    ((("network", "K"), [1.0] * 6), "expected 9 entries"),
    ((("network", "eta"), -1.0), "eta"),
    ((("network", "theta0"), [2.0] * 63), "outside Omega_0"),
    ((("network", "biases"), "many"), "biases"),
], ids=["Ki", "arc", "K", "eta", "theta0", "biases"])
def test_bad_specs_are_refused_with_the_key(change, match):
    with pytest.raises(SpecError, match=match):
        read(with_changes(SMALL_NEURAL, change))


def test_gamma_at_or_below_the_theorem_bound_has_no_solution():
    """γ ≤ 1/(2 sqrt(min K)) = 0.811 leaves no P = K − I/(4γ²) > 0: GammaRangeError (exit 1);
    just above it, P's smallest entry is min K − 1/(4γ²) and the certificate passes."""
    kind = KINDS["cooperative_neural"]
    bound = 0.5 / np.sqrt(0.38)
    for gamma in (0.8, bound):
        with pytest.raises(GammaRangeError, match="gamma_min"):
            kind.solve(read(with_changes(SMALL_NEURAL, (("network", "gamma"), float(gamma)))))
    problem = read(with_changes(SMALL_NEURAL, (("network", "gamma"), 0.82)))
    solution = kind.solve(problem)
    assert abs(solution.gamma_min - bound) < 1e-15
    assert abs(solution.P.min() - (0.38 - 0.25 / 0.82**2)) < 1e-15
    assert kind.certify(problem, solution).passed


def test_artifact_law_equals_the_designed_law_and_forgeries_are_refused(tmp_path):
    path = built(SMALL_NEURAL, tmp_path)
    loaded = runtime.load(path)
    assert isinstance(loaded, CooperativeNeuralLaw)
    problem = read(SMALL_NEURAL)
    q, qd = _state(problem, 0.5, np.random.default_rng(1))
    a, b = problem.law().terms(0.5, q, qd, np.zeros(2)), loaded.terms(0.5, q, qd, np.zeros(2))
    assert np.array_equal(a.total, b.total)
    forged = rewritten(path, tmp_path, set_item("problem/arc_center", np.array([0.24, 0.5])))
    with pytest.raises(ArtifactError, match="not on the upper half"):
        runtime.load(forged, allow_unverified=True)


def test_the_boundary_layer_is_stored_and_old_artifacts_keep_the_sgn(tmp_path):
    """The spec's φ reaches the runtime law through the artifact; an artifact without it (as
    those built before the option) runs the book's sgn(s)."""
    assert read(FULL).gains.boundary_layer == 1e-3
    path = built(with_changes(SMALL_NEURAL, (("network", "boundary_layer"), 2.5e-3)), tmp_path)
    assert runtime.load(path).gains.boundary_layer == 2.5e-3
    assert KINDS["cooperative_neural"].load(runtime.read_artifact(path))[0].gains.boundary_layer == 2.5e-3
    def without(root):
        del root.get("problem/network").items["boundary_layer"]
    old = runtime.load(rewritten(path, tmp_path, without), allow_unverified=True)
    assert old.gains.boundary_layer == 0.0


def _fast_squeeze(data):
    """(RMS of the fast part of arm A's [f_x, f_y] over 0.1 s on, fraction of control periods
    in which the period-to-period change of f_x flips sign) of a run, from the plant's squeeze
    recomputed by the constrained dynamics (``load_series``)."""
    problem = read(data)
    plant = problem.simulation.plant
    (_, scenario), = problem.simulation.cases
    result = run(problem.law(), plant, scenario)
    series = load_series(plant, problem.setup.path(), result.t, result.q, result.qd, result.tau)
    keep = series.t >= 0.1
    width = 20                                               # 40 ms of 2 ms steps
    squeeze = series.squeeze[:, :2]
    smooth = np.column_stack([np.convolve(squeeze[:, j], np.ones(width) / width, mode="same")
                              for j in range(2)])
    fast = (squeeze - smooth)[keep][width:-width]
    change = np.diff(squeeze[keep][::2, 0])                  # f_x at the 4 ms control instants
    return (float(np.sqrt(np.mean(np.sum(fast**2, axis=1)))),
            float(np.mean(np.sign(change[1:]) * np.sign(change[:-1]) < 0)))


def test_the_boundary_layer_removes_the_squeeze_chatter():
    """The first 0.6 s of ch9_neural_arc_full: with the book's sgn(s) the squeeze alternates
    period to period (more than half the periods) with a fast part above 2 mN; with φ = 1e-3
    (the specs) it is smooth (under 5 % of the periods) and the fast part under 0.5 mN
    (docs/results.md: 2.8 and 0.35 mN measured)."""
    short = with_changes(FULL, (("simulation", "duration"), 0.6))
    rms, alternation = _fast_squeeze(with_changes(short, (("network", "boundary_layer"), 0.0)))
    assert rms > 2e-3 and alternation > 0.5
    rms, alternation = _fast_squeeze(short)
    assert rms < 5e-4 and alternation < 0.05
