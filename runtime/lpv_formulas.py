"""Pure-numpy formulas of the gridded LPV laws, shared by synthesis and the runtime.

X(ρ) = Σ φ_i(ρ) X_i (Eqs. 3.32, 3.43), the state-feedback gain of Eq. (3.31), and the
output-feedback controller (3.35) rebuilt from X(ρ), Y(ρ), Ẏ by (3.39)–(3.42): stacked over
many points (:func:`of_controller_at`), or at one point with everything that does not depend
on ρ, ρ̇ computed once (:func:`of_constant_terms`, :func:`of_controller_point`).  They live
in ``runtime`` because the online laws (``runtime.laws.lpv``) evaluate exactly what the
design certified; ``synth.solvers.lpv_sf``, ``synth.solvers.lpv_of`` and the certificates of
``synth.verify.lpv`` import them from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runtime.robots.planar_kernels import Constants3

T = lambda M: np.swapaxes(M, -1, -2)  # noqa: E731


@dataclass(frozen=True)
class ControllerHat:
    """Constant linearized controller variables Â_K, B̂_K, Ĉ_K, D_K (balanced coordinates)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


@dataclass(frozen=True)
class LPVController:
    """Controller (3.35) at stacked (ρ, ρ̇): ẋ_K = A_K x_K + B_K y, u = C_K x_K + D_K y."""

    AK: np.ndarray
    BK: np.ndarray
    CK: np.ndarray
    DK: np.ndarray


def combine(weights: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """Σ_i w_i X_i, Eqs. (3.32)/(3.43): weights (P, M), coeffs (M, n, n) -> (P, n, n)."""
    return np.einsum("pm,mij->pij", weights, coeffs)


def sf_gain(B2: np.ndarray, X: np.ndarray, C1: np.ndarray, D12: np.ndarray,
            state_scaling: np.ndarray | None = None) -> np.ndarray:
    """State-feedback gain F(ρ) = -(D12ᵀD12)⁻¹ (B2ᵀ X(ρ)⁻¹ + D12ᵀ C1), law of Eq. (3.31).

    With D12 = [0; I] and C1 = [C1; C2] this is the book's u = -(B2ᵀX⁻¹ + C2) x.

    Parameters
    ----------
    B2 : (P, n, nu)
    X : (P, n, n) — X(ρ) of Eq. (3.32) in plant coordinates.
    C1 : (P, nz, n)
    D12 : (P, nz, nu) — full column rank.
    state_scaling : (n,), optional
        The diagonal T of the design; X⁻¹ is then formed as T⁻ᵀ (T⁻¹ X T⁻ᵀ)⁻¹ T⁻¹, which
        keeps precision when the plant's states have very different magnitudes.

    Returns
    -------
    F : (P, nu, n)
    """
    d = np.ones(X.shape[-1]) if state_scaling is None else np.asarray(state_scaling, float)
    Xs = X / np.multiply.outer(d, d)
    W = np.linalg.solve(Xs, B2 / d[:, None])            # X̃⁻¹ T⁻¹ B2
    lhs = np.swapaxes(W, -1, -2) / d[None, :] + np.swapaxes(D12, -1, -2) @ C1
    return -np.linalg.solve(np.swapaxes(D12, -1, -2) @ D12, lhs)


def parrott_dk(D11: np.ndarray, D12: np.ndarray, D21: np.ndarray, gamma: float) -> np.ndarray:
    """A D_K with σ_max(D11 + D12 D_K D21) < γ, Eq. (3.39): the central Parrott completion.

    In coordinates where D12 = [0; Σ12 V12ᵀ] and D21 = [0, U21 Σ21], D11 splits into
    [[D1111, D1112], [D1121, D1122]] and the central choice of the lower-right block is
    -D1122 - D1121 (γ²I - D1111ᵀD1111)⁻¹ D1111ᵀ D1112.  Zero when D11 = 0.
    """
    nz, nu = D12.shape[-2:]
    ny, nw = D21.shape[-2:]
    U, s12, V12t = np.linalg.svd(D12, full_matrices=True)
    U21, s21, V = np.linalg.svd(D21, full_matrices=True)
    Uo = np.concatenate([U[..., :, nu:], U[..., :, :nu]], axis=-1)       # [complement, range]
    Vo = np.concatenate([T(V)[..., :, ny:], T(V)[..., :, :ny]], axis=-1)
    Db = T(Uo) @ D11 @ Vo
    a, b = nz - nu, nw - ny
    D1111, D1112, D1121, D1122 = Db[..., :a, :b], Db[..., :a, b:], Db[..., a:, :b], Db[..., a:, b:]
    core = np.linalg.solve(gamma ** 2 * np.eye(b) - T(D1111) @ D1111, T(D1111) @ D1112) \
        if b else np.zeros(D1111.shape[:-2] + (0, ny))
    Kt = -D1122 - D1121 @ core
    return T(V12t) @ (Kt / s12[..., :, None] / s21[..., None, :]) @ T(U21)


def _blocks(Dcl: np.ndarray, gamma: float):
    """(-γI of size k, zeros of r × c) stacked like Dcl: the fillers of (3.40)–(3.42)."""
    lead = Dcl.shape[:-2]
    return (lambda k: -gamma * np.broadcast_to(np.eye(k), lead + (k, k)),
            lambda r, c: np.zeros(lead + (r, c)))


def _bh_lhs(D21: np.ndarray, Dcl: np.ndarray, gamma: float) -> np.ndarray:
    """Left-hand side of the linear system (3.40) whose first block row solves for B̂_Kᵀ."""
    ny, nw = D21.shape[-2:]
    gI, z = _blocks(Dcl, gamma)
    nz = Dcl.shape[-2]
    return np.block([[z(ny, ny), D21, z(ny, nz)], [T(D21), gI(nw), T(Dcl)],
                     [z(nz, ny), Dcl, gI(nz)]])


def _ch_lhs(D12: np.ndarray, Dcl: np.ndarray, gamma: float) -> np.ndarray:
    """Left-hand side of the linear system (3.41) whose first block row solves for Ĉ_K."""
    nz, nu = D12.shape[-2:]
    gI, z = _blocks(Dcl, gamma)
    nw = Dcl.shape[-1]
    return np.block([[z(nu, nu), T(D12), z(nu, nw)], [D12, gI(nz), Dcl],
                     [z(nw, nu), T(Dcl), gI(nw)]])


def _ah_weight(Dcl: np.ndarray, gamma: float) -> np.ndarray:
    """The middle matrix Q = [[-γI, D_clᵀ], [D_cl, -γI]] of Eq. (3.42), inverted there."""
    nz, nw = Dcl.shape[-2:]
    gI, _ = _blocks(Dcl, gamma)
    return np.block([[gI(nw), T(Dcl)], [Dcl, gI(nz)]])


def of_controller(A, B1, B2, C1, C2, D11, D12, D21, X, Y, Ydot, gamma: float,
                  hat: ControllerHat | None = None) -> LPVController:
    """Controller (3.35) from X(ρ), Y(ρ), Ẏ(ρ, ρ̇) by (3.39)–(3.42) and the A_K, B_K, C_K formulas.

    All arguments are stacks over the same leading axes (P, …) in one set of coordinates;
    returns the controller in those coordinates, factored with N = X - Y⁻¹, M = -Y (see
    the module docstring).  With ``hat`` the constant Â_K, B̂_K, Ĉ_K, D_K are used instead
    of (3.39)–(3.42).
    """
    ny = D21.shape[-2]
    nu = D12.shape[-1]
    if hat is None:
        DK = parrott_dk(D11, D12, D21, gamma)
    else:
        DK = np.broadcast_to(hat.D, D11.shape[:-2] + hat.D.shape)
    Dcl = D11 + D12 @ DK @ D21
    C1c = C1 + D12 @ DK @ C2
    B1c = B1 + B2 @ DK @ D21
    if hat is None:
        rhs = -np.concatenate([C2, T(B1) @ X, C1c], axis=-2)
        Bh = T(np.linalg.solve(_bh_lhs(D21, Dcl, gamma), rhs)[..., :ny, :])             # (3.40)
        rhs = -np.concatenate([T(B2), C1 @ Y, T(B1c)], axis=-2)
        Ch = np.linalg.solve(_ch_lhs(D12, Dcl, gamma), rhs)[..., :nu, :]                # (3.41)
        left = np.concatenate([X @ B1 + Bh @ D21, T(C1c)], axis=-1)
        right = np.concatenate([T(B1c), C1 @ Y + D12 @ Ch], axis=-2)
        Ah = -T(A + B2 @ DK @ C2) + left @ np.linalg.solve(_ah_weight(Dcl, gamma), right)  # (3.42)
    else:
        Ah, Bh, Ch = hat.A, hat.B, hat.C
    Yinv = np.linalg.inv(Y)
    N = X - Yinv                                          # N Mᵀ = I - XY with M = -Y
    core = Ah + Yinv @ Ydot - X @ (A - B2 @ DK @ C2) @ Y - Bh @ C2 @ Y - X @ B2 @ Ch
    AK = -np.linalg.solve(N, core) @ Yinv
    BK = np.linalg.solve(N, Bh - X @ B2 @ DK)
    CK = -(Ch - DK @ C2 @ Y) @ Yinv
    return LPVController(AK, BK, CK, np.array(DK))


def scale_states(d: np.ndarray, A=None, B=None, C=None):
    """The plant in x̃ with x = diag(d) x̃: (T⁻¹AT, T⁻¹B, CT); ``None`` entries pass through."""
    out = []
    if A is not None:
        out.append(A * d[None, :] / d[:, None])
    if B is not None:
        out.append(B / d[:, None])
    if C is not None:
        out.append(C * d[None, :])
    return out


def scaled_plant(p: dict, d: np.ndarray, su: np.ndarray, sy: np.ndarray) -> dict:
    """Plant stacks of Eq. (3.34) in x = T x̃, u = S_u ũ, ỹ = S_y y (T = diag d, S_u = diag su,
    S_y = diag sy): the balanced coordinates the output-feedback controller is rebuilt in.
    ``p`` may omit A (the ρ-independent blocks of :func:`of_constant_terms`)."""
    B1, C1 = scale_states(d, B=p["B1"], C=p["C1"])
    (B2,) = scale_states(d, B=p["B2"] * su)
    (C2,) = scale_states(d, C=sy[:, None] * p["C2"])
    out = dict(B1=B1, B2=B2, C1=C1, C2=C2, D11=p["D11"], D12=p["D12"] * su,
               D21=sy[:, None] * p["D21"])
    if "A" in p:
        (out["A"],) = scale_states(d, A=p["A"])
    return out


def quasi_lpv_a(robot, q, qd) -> np.ndarray:
    """A(q, q̇) = [[0, I], [0, -M0⁻¹(q) C0(q, q̇)]] of the error dynamics (3.4), shape (2n, 2n).

    ``robot`` is a :class:`runtime.robots.PlanarArm` (the nominal model M0, C0).
    """
    n = robot.n
    A = np.eye(2 * n, k=n)                                # [[0, I], [0, 0]]
    A[n:, n:] = -np.linalg.solve(robot.mass_matrix(q), robot.coriolis_matrix(q, qd))
    return A


def quasi_lpv_block3(k: Constants3, q, qd, sin=math.sin, cos=math.cos) -> list[float]:
    """-M0⁻¹(q) C0(q, q̇) of :func:`quasi_lpv_a` for a 3-link arm on floats, row-major (9 values).

    M0 by the closed form of ``runtime.robots.planar_kernels.model3`` (its upper triangle);
    C0 = Lᵀ Cφ L with Cφ_kj = S_kj ω_j, S_kj = D_kj sin(φ_k − φ_j) (S₁₂ = −D₁₂ sin q₂,
    S₁₃ = −D₁₃ sin(q₂ + q₃), S₂₃ = −D₂₃ sin q₃, S antisymmetric) and ω = L q̇, summed as
    suffix sums (the Christoffel form of ``PlanarArm.coriolis_matrix``); the three columns
    of M0⁻¹C0 by one LDLᵀ factorization of M0 (that of ``planar_kernels.solve3``).
    ``q``, ``qd`` are sequences of three floats.
    """
    D11, D22, D33, D12, D13, D23 = k[:6]
    _, q2, q3 = q
    w1, v2, v3 = qd
    q23 = q2 + q3
    K12, K13, K23 = D12 * cos(q2), D13 * cos(q23), D23 * cos(q3)
    M23 = K23 + D33
    M22 = D22 + 2.0 * K23 + D33
    M13 = K13 + M23
    M12 = K12 + K13 + M22
    M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
    P12, P13, P23 = D12 * sin(q2), D13 * sin(q23), D23 * sin(q3)
    w2 = w1 + v2
    w3 = w2 + v3
    a12, a13, a21, a23, a31, a32 = -P12 * w2, -P13 * w3, P12 * w1, -P23 * w3, P13 * w1, P23 * w2
    c31, c32 = a31 + a32, a32                                   # row 3 of C0 (c33 = 0)
    c21, c22, c23 = a21 + a23 + c31, a23 + c32, a23             # rows 2 and 3 summed
    c11, c12, c13 = a12 + a13 + c21, a12 + a13 + c22, a13 + c23
    l21, l31 = M12 / M11, M13 / M11                             # M0 = L D Lᵀ
    d2 = M22 - l21 * M12
    u32 = M23 - l31 * M12
    l32 = u32 / d2
    d3 = D33 - l31 * M13 - l32 * u32
    y2 = c21 - l21 * c11                                        # column 1: r = (c11, c21, c31)
    x3 = (c31 - l31 * c11 - l32 * y2) / d3
    x2 = y2 / d2 - l32 * x3
    o11, o21, o31 = -(c11 / M11 - l21 * x2 - l31 * x3), -x2, -x3
    y2 = c22 - l21 * c12                                        # column 2: (c12, c22, c32)
    x3 = (c32 - l31 * c12 - l32 * y2) / d3
    x2 = y2 / d2 - l32 * x3
    o12, o22, o32 = -(c12 / M11 - l21 * x2 - l31 * x3), -x2, -x3
    y2 = c23 - l21 * c13                                        # column 3: (c13, c23, 0)
    x3 = (-l31 * c13 - l32 * y2) / d3
    x2 = y2 / d2 - l32 * x3
    return [o11, o12, -(c13 / M11 - l21 * x2 - l31 * x3), o21, o22, -x2, o31, o32, -x3]


def state_feedback_form(p: dict) -> dict:
    """The book's state-feedback plant (3.29) — A, B1, B2, C1, C2 with z = [C1 x; C2 x + u] —
    in the solver's partition: C1 → [C1; C2], D12 → [0; I], D11 = 0."""
    C1, C2, B2 = p["C1"], p["C2"], p["B2"]
    lead, nz1, nu = C1.shape[:-2], C1.shape[-2], B2.shape[-1]
    D12 = np.concatenate([np.zeros(lead + (nz1, nu)), np.broadcast_to(np.eye(nu), lead + (nu, nu))],
                         axis=-2)
    return dict(A=p["A"], B1=p["B1"], B2=B2, C1=np.concatenate([C1, C2], axis=-2), D12=D12)


def of_controller_at(p: dict, phi, psi, dpsi, rho_dot, X, Y, state_scaling, input_scaling,
                     output_scaling, gamma: float, hat: ControllerHat | None = None) -> LPVController:
    """Controller (3.35) at P points, in the plant's own input/output units.

    ``p`` holds plant stacks (P, ·, ·) of Eq. (3.34); φ (P, Mx), ψ (P, My) and ∂ψ/∂ρ
    (P, My, m) the bases at the points, ``rho_dot`` (P, m); ``X`` (Mx, n, n), ``Y``
    (My, n, n) the coefficients of Eq. (3.43) in plant coordinates.  The controller is
    rebuilt by :func:`of_controller` in the design's balanced coordinates (state scaling
    T, input S_u and output S_y scalings) and mapped back: A_K, B_K S_y, S_u C_K, S_u D_K S_y.
    """
    d = np.asarray(state_scaling, float)
    su, sy = np.asarray(input_scaling, float), np.asarray(output_scaling, float)
    ps = scaled_plant(p, d, su, sy)
    dd = np.multiply.outer(d, d)[None]
    Xc, Yc = X * dd, Y / dd
    Ydot = np.einsum("pmj,pj,mab->pab", dpsi, rho_dot, Yc)
    K = of_controller(*(ps[k] for k in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")),
                      combine(phi, Xc), combine(psi, Yc), Ydot, gamma, hat)
    return LPVController(K.AK, K.BK * sy, su[:, None] * K.CK, su[:, None] * K.DK * sy)


@dataclass(frozen=True)
class AffineBlocks:
    """Matrices affine in basis weights w, M(w) = M_0 + Σ_i w_i M_i, evaluated together.

    ``coeffs`` (1 + M, total) holds every matrix's M_0, M_1, …, M_M flattened side by side;
    ``blocks`` gives each matrix's name, start, stop and shape in a row.
    """

    coeffs: np.ndarray
    blocks: tuple

    def at(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """Every M(w) at the weights w (M,), by name."""
        row = self.coeffs[0] + w @ self.coeffs[1:]
        return {name: row[a:b].reshape(shape) for name, a, b, shape in self.blocks}


def affine_blocks(constant: dict, linear: list[dict]) -> AffineBlocks:
    """:class:`AffineBlocks` from the parts M_0 (``constant``) and M_i (``linear[i]``), by name."""
    blocks, start = [], 0
    for name, value in constant.items():
        blocks.append((name, start, start + value.size, value.shape))
        start += value.size
    coeffs = np.stack([np.concatenate([np.ravel(part[name]) for name in constant])
                       for part in [constant, *linear]])
    return AffineBlocks(coeffs, tuple(blocks))


@dataclass(frozen=True)
class OFConstantTerms:
    """What the controller (3.35) needs that does not depend on (ρ, ρ̇) (:func:`of_constant_terms`).

    In balanced coordinates, with B̂_K = B0 - (G X)ᵀ and Ĉ_K = C0 - H Y the solutions of the
    constant systems (3.40), (3.41), and W = Q⁻¹ of (3.42):

    ``x``, affine in φ: X, XB2 = X B2, E = X B2 D_K C2 - B̂_K C2, BK = (B̂_K - X B2 D_K) S_y
    and L = X B1 + B̂_K D21;
    ``y``, affine in ψ: Y, Ch = Ĉ_K, CK = S_u (D_K C2 Y - Ĉ_K), and with
    V = W [B1cᵀ; C1 Y + D12 Ĉ_K] split after its first nw rows, R = V_1 and
    Ah = C1cᵀ V_2 - (B2 D_K C2)ᵀ, so that Â_K = Ah - Aᵀ + L R.
    With ``hat`` (the book's constant variant) B̂_K, Ĉ_K are constant, Ah = Â_K, and there
    are no L, R.  ``Y`` (My, n²) are the coefficients of Ẏ, ``a_scale`` maps A to T⁻¹AT,
    ``DK_plant`` is S_u D_K S_y.
    """

    x: AffineBlocks
    y: AffineBlocks
    Y: np.ndarray
    a_scale: np.ndarray
    DK_plant: np.ndarray
    hat: ControllerHat | None


def of_constant_terms(p: dict, X, Y, state_scaling, input_scaling, output_scaling, gamma: float,
                      hat: ControllerHat | None = None) -> OFConstantTerms:
    """The ρ-independent part of :func:`of_controller_at` for a plant whose only varying block is A.

    ``p`` holds the constant blocks B1, B2, C1, C2, D11, D12, D21 of Eq. (3.34), each 2-D;
    the other arguments are those of :func:`of_controller_at`.  D_K is the Parrott
    completion (3.39) (or ``hat.D``); the systems (3.40), (3.41) and the weight Q of (3.42)
    do not depend on ρ and are solved once, which leaves every term of the A_K, B_K, C_K
    formulas affine in X(ρ) or Y(ρ) (:class:`OFConstantTerms`) for
    :func:`of_controller_point`.

    Examples
    --------
    >>> import numpy as np
    >>> p = dict(B1=np.array([[1.0, 0.0]]), B2=np.ones((1, 1)), C1=np.array([[1.0], [0.0]]),
    ...          C2=np.ones((1, 1)), D11=np.zeros((2, 2)), D12=np.array([[0.0], [1.0]]),
    ...          D21=np.array([[0.0, 1.0]]))
    >>> X, Y, one = 2.0 * np.ones((1, 1, 1)), np.ones((1, 1, 1)), np.ones(1)
    >>> terms = of_constant_terms(p, X, Y, one, one, one, 5.0)
    >>> A = -np.ones((1, 1))
    >>> K = of_controller_point(terms, A, one, one, np.zeros((1, 1)), np.zeros(1))
    >>> stacks = {k: v[None] for k, v in dict(p, A=A).items()}
    >>> ref = of_controller_at(stacks, one[None], one[None], np.zeros((1, 1, 1)), np.zeros((1, 1)),
    ...                        X, Y, one, one, one, 5.0)
    >>> bool(np.allclose(K.AK, ref.AK[0]) and np.allclose(K.CK, ref.CK[0]))
    True
    """
    d = np.asarray(state_scaling, float)
    su, sy = np.asarray(input_scaling, float), np.asarray(output_scaling, float)
    ps = scaled_plant(p, d, su, sy)
    B1, B2, C1, C2, D11, D12, D21 = (ps[k] for k in ("B1", "B2", "C1", "C2", "D11", "D12", "D21"))
    n, (ny, nw), (nz, nu) = d.size, D21.shape, D12.shape
    dd = np.multiply.outer(d, d)
    Xc, Yc = X * dd, Y / dd
    DK = parrott_dk(D11, D12, D21, gamma) if hat is None else hat.D              # (3.39)
    BDC = B2 @ DK @ C2
    Z = np.zeros((n, n))
    if hat is None:
        Dcl = D11 + D12 @ DK @ D21
        C1c, B1c = C1 + D12 @ DK @ C2, B1 + B2 @ DK @ D21
        S = np.linalg.inv(_bh_lhs(D21, Dcl, gamma))[:ny]                         # (3.40)
        B0, G = -T(S[:, :ny] @ C2 + S[:, ny + nw:] @ C1c), S[:, ny:ny + nw] @ T(B1)
        S = np.linalg.inv(_ch_lhs(D12, Dcl, gamma))[:nu]                         # (3.41)
        C0, H = -(S[:, :nu] @ T(B2) + S[:, nu + nz:] @ T(B1c)), S[:, nu:nu + nz] @ C1
        W = np.linalg.inv(_ah_weight(Dcl, gamma))                                # (3.42)
    else:
        B0, G, C0, H = hat.B, np.zeros((ny, n)), hat.C, np.zeros((nu, n))

    def x_blocks(X, Bh):
        out = dict(X=X, XB2=X @ B2, E=X @ BDC - Bh @ C2, BK=(Bh - X @ B2 @ DK) * sy)
        return out if hat is not None else dict(out, L=X @ B1 + Bh @ D21)

    def y_blocks(Y, Ch, c):
        out = dict(Y=Y, Ch=Ch, CK=su[:, None] * (DK @ C2 @ Y - Ch))
        if hat is not None:
            return dict(out, Ah=c * hat.A)
        V = W @ np.concatenate([c * T(B1c), C1 @ Y + D12 @ Ch])
        return dict(out, R=V[:nw], Ah=T(C1c) @ V[nw:] - c * T(BDC))

    return OFConstantTerms(
        affine_blocks(x_blocks(Z, B0), [x_blocks(Xi, -T(G @ Xi)) for Xi in Xc]),
        affine_blocks(y_blocks(Z, C0, 1.0), [y_blocks(Yi, -H @ Yi, 0.0) for Yi in Yc]),
        Yc.reshape(-1, n * n), d[None, :] / d[:, None], su[:, None] * DK * sy, hat)


def of_controller_point(terms: OFConstantTerms, A, phi, psi, dpsi, rho_dot) -> LPVController:
    """Controller (3.35) at one (ρ, ρ̇) from :func:`of_constant_terms`, in plant units.

    ``A`` (n, n) is the plant's A(ρ); φ (Mx,), ψ (My,), ∂ψ/∂ρ (My, m) the bases at ρ and
    ``rho_dot`` (m,).  Equal to :func:`of_controller_at` at that point up to round-off:
    the same (3.39)–(3.42) and A_K, B_K, C_K formulas with their constant parts solved in
    advance, and one factorization of N = X - Y⁻¹ for A_K and B_K.
    """
    t = terms
    n = A.shape[-1]
    As = A * t.a_scale
    x, y = t.x.at(phi), t.y.at(psi)
    X, Y = x["X"], y["Y"]
    Ydot = ((dpsi @ rho_dot) @ t.Y).reshape(n, n)
    Yinv = np.linalg.inv(Y)
    # Â_K + Y⁻¹Ẏ - X(A - B2 D_K C2)Y - B̂_K C2 Y - X B2 Ĉ_K, the bracket of the A_K formula
    core = y["Ah"] + (x["E"] - X @ As) @ Y - x["XB2"] @ y["Ch"] + Yinv @ Ydot
    if t.hat is None:
        core += x["L"] @ y["R"] - As.T                                  # Â_K of (3.42)
    sol = np.linalg.solve(X - Yinv, np.concatenate([core, x["BK"]], axis=1))
    return LPVController(-sol[:, :n] @ Yinv, sol[:, n:], y["CK"] @ Yinv, t.DK_plant.copy())


# ---------------------------------------------------------------------- one step, one solve

# ``solve_vector(M, b, out=None)``: x with M x = b for a square float64 M and a vector b (or
# stacks (…, m, m), (…, m), every pair), by the LAPACK gesv gufunc behind numpy.linalg.solve
# (the same result) without that wrapper's checks and error-state context, which cost 3.3×
# a 6 × 6 solve (docs/performance.md); ``out`` receives x.  A singular M gives NaN (and
# numpy's RuntimeWarning) instead of LinAlgError: the callers' finiteness check refuses it.
try:
    from numpy.linalg._umath_linalg import solve1 as solve_vector
except ImportError:      # pragma: no cover - a numpy without the module: the public wrapper
    def solve_vector(M, b, out=None):
        x = np.linalg.solve(M, np.asarray(b, float)[..., None])[..., 0]
        if out is not None:
            out[...] = x
        return x if out is None else out


def fold_matrix(constant: np.ndarray, varying) -> np.ndarray:
    """E with [1, w_1, …, w_M] = E [1, w_V] for basis values w of which those outside the
    indexes ``varying`` are the constants ``constant`` (M,): the constant ones folded into
    the affine part, shape (1 + M, 1 + |V|)."""
    varying = list(varying)
    E = np.zeros((1 + constant.size, 1 + len(varying)))
    E[0, 0] = 1.0
    E[1:, 0] = np.where(np.isin(np.arange(constant.size), varying), 0.0, constant)
    for j, i in enumerate(varying):
        E[1 + i, 1 + j] = 1.0
    return E


def _folded(blocks: AffineBlocks, E: np.ndarray) -> list[dict[str, np.ndarray]]:
    """The matrices of ``blocks`` in the folded weights [1, w_V] (:func:`fold_matrix`)."""
    return [{name: row[a:b].reshape(shape) for name, a, b, shape in blocks.blocks}
            for row in E.T @ blocks.coeffs]


@dataclass(frozen=True)
class TustinStep:
    """One bilinear step of the controller (3.35) as one 2n × 2n linear system.

    With S = X Y - I, the bracket ``core`` of the A_K formula (:func:`of_controller_point`),
    A_K = -N⁻¹ core Y⁻¹, B_K = N⁻¹ B_x, C_K = C_y Y⁻¹ and N = X - Y⁻¹ (so N Y = S,
    I ∓ hA_K/2 = N⁻¹ (S ± h core/2) Y⁻¹), the update x⁺ = (I - hA_K/2)⁻¹ [(I + hA_K/2) x +
    h B_K y] is x⁺ = x + h Y s with (S + h core/2) s = B_x y - core z and Y z = x, and
    u = C_y z + D_K y.  In v = z + h s/2 the core enters once, S s + core v = B_x y; its one
    term that is not polynomial in the weights, Y⁻¹Ẏ, is cleared by multiplying that row by
    Y (K = Y core = Ẏ + Y core′).  The unknowns (s, v) solve

        [ -h/2 Y   Y ] [s]   [ x       ]
        [  Y S     K ] [v] = [ Y B_x y ],

    and x⁺ = x + h Y s, u = C_y (v - h s/2) + D_K y.  This is the (3n + ny)-square system
    of s, v, a = Y⁻¹Ẏ v and y with a and y eliminated; the increment h Y s stays an unknown,
    so x⁺ - x is not a difference of two O(x) numbers.

    Every block is linear in the weights ω = [w_y ⊗ w_x ⊗ w_y, ∂ψ_i/∂ρ_j ρ̇_j] (the folded
    basis weights, :func:`fold_matrix`, whose first entries are 1), except K's terms in the
    varying entries α of A(ρ), linear in ω ⊗ [1, α].  :meth:`solve` makes two products:
    [1, α] with ``alpha_coeffs`` writes the rows of ``coeffs`` of the block row [Y S, K],
    then ``coeffs`` with ω gives in one vector the system, the matrix
    W = [[D_K, 0], [0, I], [Y B_x, 0]] and the output matrix
    O = [[I, hY, 0, 0], [0, -h/2 C_y, C_y, I]].  Both products, W [y; x] (= [D_K y; x; Y B_x y])
    and the solve write into arrays allocated here (numpy ``out=``) through fixed views,
    around one buffer [1, α, ω, y, x, s, v, D_K y, rhs] whose first part is set from one
    list; O times its part [x, s, v, D_K y] is [x⁺; u].
    Each call overwrites all it reads, so a step depends on its arguments only; one
    instance must not run two steps at once (threads).

    Attributes
    ----------
    alpha_coeffs : ndarray, shape (1 + nα, 2n² · len(ω))
        The block row [Y S, K]'s coefficients of every weight, for [1, α] (entry, then
        weight, row-major).
    coeffs : ndarray, shape (4n² + (nu + 2n)(ny + n) + (n + nu)(3n + nu), len(ω))
        The system (its rows 2n²…4n² rewritten at every step), W and O, row-major, per weight.
    n, ny, nu : int
        Controller states, measurements, inputs.
    """

    alpha_coeffs: np.ndarray
    coeffs: np.ndarray
    n: int
    ny: int
    nu: int

    def __post_init__(self):
        n, ny, nu, nn = self.n, self.ny, self.nu, self.n * self.n
        coeffs = self.coeffs.copy()                      # rows 2n²…4n² are written per step
        na, nw = self.alpha_coeffs.shape[0], coeffs.shape[1]
        R = np.zeros(coeffs.shape[0])
        buf = np.zeros(na + nw + 5 * n + ny + nu)
        w, y = 4 * nn + (nu + 2 * n) * (ny + n), na + nw        # y: where [y, x, …] starts
        views = dict(coeffs=coeffs, _alpha_out=coeffs[2 * nn:4 * nn].reshape(-1), _R=R,
                     _M=R[:4 * nn].reshape(2 * n, 2 * n), _W=R[4 * nn:w].reshape(nu + 2 * n, ny + n),
                     _O=R[w:].reshape(n + nu, 3 * n + nu), _buf=buf, _inputs=slice(0, y + ny + n),
                     _alpha1=buf[:na], _omega=buf[na:y], _yx=buf[y:y + ny + n],
                     _sv=buf[y + ny + n:y + ny + 3 * n], _out=buf[y + ny:y + ny + 3 * n + nu],
                     _w=buf[y + ny + 3 * n:], _b=buf[y + ny + 3 * n + nu:])
        for name, value in views.items():
            object.__setattr__(self, name, value)

    def __reduce__(self):
        """Copies and pickles are built anew, with their own buffers and views (a pickled
        view would come back as an unrelated array)."""
        return TustinStep, (self.alpha_coeffs, self.coeffs, self.n, self.ny, self.nu)

    def solve(self, weights, alpha, x, y) -> tuple[list, list]:
        """(u, x⁺) as lists of floats from the weights ω, the varying entries α of A(ρ) and
        x, y (class docstring; all sequences of floats)."""
        self._buf[self._inputs] = [1.0, *alpha, *weights, *y, *x]
        np.dot(self._alpha1, self.alpha_coeffs, out=self._alpha_out)
        np.dot(self.coeffs, self._omega, out=self._R)
        np.dot(self._W, self._yx, out=self._w)
        solve_vector(self._M, self._b, out=self._sv)
        res = self._O.dot(self._out).tolist()
        return res[self.n:], res[:self.n]


@dataclass(frozen=True)
class StateFeedbackStep:
    """u = H z with X_D z = x, X_D (and H unless it is constant) one product of the weights
    [1, φ_V] with ``coeffs`` (the state-feedback law's ``_control``), into arrays allocated
    here: a buffer [1, φ_V, x, z] set from one list, the product [X_D, H], the solve into z.
    One instance must not run two steps at once (threads).

    Attributes
    ----------
    coeffs : ndarray, shape (1 + |V|, n² or n² + nu n)
        X_D, then H where it varies, row-major, per weight.
    H : ndarray or None
        The constant H (nu, n); None when ``coeffs`` holds H.
    n : int
        States.
    """

    coeffs: np.ndarray
    H: np.ndarray | None
    n: int

    def __post_init__(self):
        n, nv = self.n, self.coeffs.shape[0]
        buf, P = np.zeros(nv + 2 * n), np.zeros(self.coeffs.shape[1])
        views = dict(_buf=buf, _inputs=slice(0, nv + n), _w=buf[:nv], _x=buf[nv:nv + n],
                     _z=buf[nv + n:], _P=P, _XD=P[:n * n].reshape(n, n),
                     _H=self.H if self.H is not None else P[n * n:].reshape(-1, n))
        for name, value in views.items():
            object.__setattr__(self, name, value)

    def __reduce__(self):
        """Copies and pickles are built anew, with their own buffers (see TustinStep)."""
        return StateFeedbackStep, (self.coeffs, self.H, self.n)

    def control(self, values, x) -> list:
        """u as a list of floats from the varying basis values φ_V and x (sequences of floats)."""
        self._buf[self._inputs] = [1.0, *values, *x]
        np.dot(self._w, self.coeffs, out=self._P)
        solve_vector(self._XD, self._x, out=self._z)
        return self._H.dot(self._z).tolist()


def tustin_step(terms: OFConstantTerms, Ex: np.ndarray, Ey: np.ndarray, rate_terms,
                a_constant: np.ndarray, a_entries, dt: float) -> TustinStep:
    """The :class:`TustinStep` of :func:`of_constant_terms`'s controller at period ``dt``.

    The weights are [w_y,i w_x,k w_y,j for (i, k, j) row-major, then one term
    ∂ψ_i/∂ρ_j ρ̇_j of Ẏ = Σ_i ψ̇_i Y_i per entry i of ``rate_terms``]; the α are the
    entries ``a_entries`` of A(ρ), in that order.  A term linear
    in w_y sits on the weight (i, 0, 0), one linear in w_x ⊗ w_y on (0, k, j), a constant on
    (0, 0, 0) (the first folded weights are 1).

    Parameters
    ----------
    terms : OFConstantTerms
    Ex, Ey : ndarray
        :func:`fold_matrix` of the φ and ψ bases.
    rate_terms : sequence of int
        The basis index i of each rate weight (the terms of ψ̇_i that are not identically 0).
    a_constant : ndarray, shape (n, n)
        A(ρ) with its varying entries at 0 (plant coordinates).
    a_entries : sequence of (int, int)
        The entries of A(ρ) that vary.
    dt : float
        Control period h (s).
    """
    xs, ys = _folded(terms.x, Ex), _folded(terms.y, Ey)
    n = a_constant.shape[0]
    ny, nu = xs[0]["BK"].shape[1], ys[0]["CK"].shape[0]
    h, hat = float(dt), terms.hat is not None
    As0, scale = a_constant * terms.a_scale, terms.a_scale
    triples = [(i, k, j) for i in range(len(ys)) for k in range(len(xs)) for j in range(len(ys))]
    nw = len(triples) + len(rate_terms)
    top, W, O = np.zeros((nw, n, 2 * n)), np.zeros((nw, nu + 2 * n, ny + n)), \
        np.zeros((nw, n + nu, 3 * n + nu))
    row = np.zeros((1 + len(a_entries), nw, n, 2 * n))   # [Y S, K] of weight t, for [1, α]
    for t, (i, k, j) in enumerate(triples):
        Yi, X, Yj, xk, yj = ys[i]["Y"], xs[k]["X"], ys[j]["Y"], xs[k], ys[j]
        core = xk["E"] @ Yj - xk["XB2"] @ yj["Ch"] - X @ As0 @ Yj    # core of pair (k, j)
        if k == 0:
            core += yj["Ah"]
        if not hat:
            core += xk["L"] @ yj["R"]
        row[0, t, :, :n] = Yi @ X @ Yj                            # Y X Y of Y S
        row[0, t, :, n:] = Yi @ core                              # Y core′
        for e, (r, c) in enumerate(a_entries):                    # -Y X E_rc Y of Y X A_s Y
            row[1 + e, t, :, n:] = -scale[r, c] * np.outer(Yi @ X[:, r], Yj[c, :])
        if j == 0:
            W[t, nu + n:, :ny] = Yi @ xk["BK"]                    # Y B_x
        if k == 0 and j == 0:                                     # the terms linear in w_y
            row[0, t, :, :n] -= Yi                                # -Y of Y S
            if not hat:                                           # -Y A_sᵀ of Â_K (3.42)
                row[0, t, :, n:] -= Yi @ As0.T
                for e, (r, c) in enumerate(a_entries):
                    row[1 + e, t, :, n + r] -= scale[r, c] * Yi[:, c]
            top[t] = np.concatenate([-0.5 * h * Yi, Yi], axis=1)
            O[t, :n, n:2 * n] = h * Yi
            O[t, n:, n:2 * n] = -0.5 * h * ys[i]["CK"]
            O[t, n:, 2 * n:3 * n] = ys[i]["CK"]
    W[0, :nu, :ny] = terms.DK_plant                               # constants: D_K y, x;
    W[0, nu:nu + n, ny:] = np.eye(n)                              # x, D_K y of x⁺, u
    O[0, :n, :n] = np.eye(n)
    O[0, n:, 3 * n:] = np.eye(nu)
    for t, i in enumerate(rate_terms, start=len(triples)):        # Ẏ = Σ ψ̇_i Y_i in K
        row[0, t, :, n:] = terms.Y[i].reshape(n, n)
    flat = [M.reshape(nw, -1).T for M in (top, np.zeros((nw, 2 * n * n)), W, O)]
    return TustinStep(row.transpose(0, 2, 3, 1).reshape(1 + len(a_entries), -1),
                      np.concatenate(flat), n, ny, nu)
