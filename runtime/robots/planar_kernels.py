"""Float kernels of the planar arm's dynamics, closures over the arm's constants.

For the simulation's inner loop (four forward-dynamics evaluations per RK4 step) a numpy
evaluation of Eq. (2.1) on a 3-link arm costs tens of small-array calls of about a microsecond
each; the same arithmetic on Python floats costs far less.  :func:`kernels` evaluates the
formulas of ``runtime.robots.planar_arm`` on floats: with φ = L q the cumulative sums of the
joint angles and ω = L q̇ those of the rates,

    K_kj = D_kj cos(φ_k − φ_j),   S_kj = D_kj sin(φ_k − φ_j)  (S_jk = −S_kj, S_kk = 0),
    M = Lᵀ K L        (suffix sums over rows and columns),
    b = Lᵀ (S ω² + g β ∘ cos φ) + f_v ∘ q̇    (suffix sums),

and q̈ = M⁻¹ (τ − b) by an LDLᵀ factorization (M is symmetric positive definite).  With some
joints held by their brakes (Eq. 6.2, ``runtime.robots.actuation``) :func:`held_kernels`
solves the unlocked block M_uu only and, where it is asked for, gives the brake torques.
No code is generated or compiled: the kernels are plain functions.

For three links (the UARM of the book's experiments) the same formulas are written out in
closed form (:func:`model3`, :func:`forward3_scalars`): with φ₁ − φ₂ = −q₂, φ₂ − φ₃ = −q₃ and
φ₁ − φ₃ = −(q₂ + q₃), K and S need only cos and sin of q₂, q₃ and q₂ + q₃; the suffix sums
give M₃₃ = D₃₃, M₂₃ = K₂₃ + D₃₃, M₂₂ = D₂₂ + 2 K₂₃ + D₃₃, M₁₃ = K₁₃ + M₂₃,
M₁₂ = K₁₂ + K₁₃ + M₂₂, M₁₁ = D₁₁ + 2 K₁₂ + 2 K₁₃ + M₂₂, and the 3×3 solve is an LDLᵀ
written out.  (Many runs at once: ``runtime.batch_arm``.)

The kernels take and return sequences of Python floats and check nothing: the callers
validate at their boundary.  On a non-finite input ``math`` raises where numpy would return
NaN; :class:`~runtime.robots.planar_arm.PlanarArm` then falls back to its numpy methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import Callable, NamedTuple

from runtime.integration import rk4_step


@dataclass(frozen=True)
class Kernels:
    """The unchecked float kernels of one arm.

    Attributes
    ----------
    forward : callable
        ``forward(q, qd, tau) -> list`` of the n accelerations q̈ = M⁻¹ (τ − b), Eq. (2.1).
    torque : callable
        ``torque(q, qd, v, a) -> list`` of the n torques M(q) a + C(q, q̇) v + F(q̇) + G(q)
        (Eq. 2.1 with the vectors of the regressor form, Property 4.1); the inverse dynamics
        is ``torque(q, qd, qd, qdd)``.
    forward_scalars : callable or None
        For three links, ``forward_scalars(q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3)``:
        ``forward`` on the nine floats as arguments (:func:`forward3_scalars`, which
        ``forward`` calls); None for other n.
    inverse_scalars : callable or None
        For three links, ``inverse_scalars(q1, q2, q3, v1, v2, v3, a1, a2, a3) -> [τ1, τ2, τ3]``:
        ``torque(q, qd, qd, qdd)`` on the nine floats as arguments, bit for bit
        (:func:`inverse3_scalars`); None for other n.
    rk4_step : callable or None
        For three links, the RK4 step of ``runtime.integration.rk4_step3_scalars`` over
        ``forward_scalars`` with the kernel's body written into its stages, bit for bit
        (:func:`rk4_forward3`); None for other n.
    """

    forward: Callable
    torque: Callable
    forward_scalars: Callable | None = None
    inverse_scalars: Callable | None = None
    rk4_step: Callable | None = None


@dataclass(frozen=True)
class HeldKernels:
    """The unchecked float kernels of one arm with some joints held by their brakes, Eq. (6.2).

    Attributes
    ----------
    forward : callable
        ``forward(q, qd, tau) -> list`` of the n accelerations: q̈_u = M_uu⁻¹ (τ_u − b_u) by
        the LDLᵀ factorization of the unlocked block only, q̈_ℓ = 0 (``runtime.robots.actuation``).
    holding : callable
        ``holding(q, qd, tau) -> list`` of the n brake torques h_ℓ = M_ℓu q̈_u + b_ℓ − τ_ℓ,
        0 at the unlocked joints.

    Both assume q̇_ℓ = 0, as ``runtime.robots.actuation.constrained_dynamics`` requires.
    """

    forward: Callable
    holding: Callable


def _model(D, g, f, q, qd, v=None):
    """M (full, symmetric, lists of floats) and b = C(q, q̇) w + F(q̇) + G(q) with w = q̇, or
    w = ``v`` (C v = Lᵀ S (ω ∘ L v), module docstring), from the formulas above."""
    n = len(q)
    r = range(n)
    p, w, acc_p, acc_w = [], [], 0.0, 0.0
    for i in r:
        acc_p, acc_w = acc_p + q[i], acc_w + qd[i]
        p.append(acc_p)
        w.append(acc_w)
    if v is None:
        ww = [x * x for x in w]
    else:
        ww, acc = [], 0.0
        for i in r:
            acc += v[i]
            ww.append(w[i] * acc)
    K = [[0.0] * n for _ in r]
    S = [[0.0] * n for _ in r]
    for k in r:
        K[k][k] = D[k][k]
        for j in range(k + 1, n):
            d = p[k] - p[j]
            K[k][j] = K[j][k] = D[k][j] * math.cos(d)
            S[k][j] = D[k][j] * math.sin(d)
            S[j][k] = -S[k][j]
    # R_kj = Σ_{l ≥ j} K_kl, then M_ij = Σ_{k ≥ i} R_kj: M = Lᵀ K L (suffix sums).
    R = [[0.0] * n for _ in r]
    for k in r:
        acc = 0.0
        for j in reversed(r):
            acc = K[k][j] + acc if j < n - 1 else K[k][j]
            R[k][j] = acc
    M = [[0.0] * n for _ in r]
    for j in r:
        acc = 0.0
        for i in reversed(r):
            acc = R[i][j] + acc if i < n - 1 else R[i][j]
            M[i][j] = acc
    # Absolute-angle torque t_k = Σ_j S_kj ω_j² + g β_k cos φ_k, then b = Lᵀ t + f_v ∘ q̇.
    b, acc = [0.0] * n, 0.0
    for i in reversed(r):
        tk = 0.0
        for j in r:
            if j != i:
                tk = tk + S[i][j] * ww[j]
        tk = tk + g[i] * math.cos(p[i])
        acc = tk + acc if i < n - 1 else tk
        b[i] = acc + f[i] * qd[i]
    return M, b


def _solve(M, rhs, free) -> list[float]:
    """x with M_uu x_u = rhs_u by LDLᵀ over the joints of ``free`` (0 elsewhere)."""
    n = len(rhs)
    e, L, U = {}, {}, {}
    for a, j in enumerate(free):
        before = free[:a]
        s = M[j][j]
        for k in before:
            s = s - L[j, k] * U[j, k]
        e[j] = s
        for i in free[a + 1:]:
            s = M[i][j]
            for k in before:
                s = s - L[i, k] * U[j, k]
            U[i, j] = s
            L[i, j] = s / e[j]
    y = {}
    for a, i in enumerate(free):
        s = rhs[i]
        for k in free[:a]:
            s = s - L[i, k] * y[k]
        y[i] = s
    x = [0.0] * n
    for a in reversed(range(len(free))):
        i = free[a]
        s = y[i] / e[i]
        for k in free[a + 1:]:
            s = s - L[k, i] * x[k]
        x[i] = s
    return x


def _constants(coupling, gravity_moments, friction):
    n = len(friction)
    D = [[float(coupling[min(k, j), max(k, j)]) for j in range(n)] for k in range(n)]
    return D, [float(x) for x in gravity_moments], [float(x) for x in friction]


def kernels(coupling, gravity_moments, friction) -> Kernels:
    """The float kernels of the arm with matrix D, moments g β and friction f_v.

    Parameters
    ----------
    coupling : numpy.ndarray, shape (n, n)
        The symmetric matrix D of ``runtime.robots.planar_arm`` (only its upper triangle is read).
    gravity_moments, friction : numpy.ndarray, shape (n,)
        g β_k (N m) and the viscous coefficients f_v (N m s/rad).

    Returns
    -------
    Kernels
    """
    D, g, f = _constants(coupling, gravity_moments, friction)
    every = list(range(len(f)))
    if len(f) == 3:
        k = constants3(D, g, f)
        scalars = forward3_scalars(k)
        return Kernels(partial(_forward3, scalars), partial(_torque3, k), scalars,
                       inverse3_scalars(k), rk4_forward3(k))

    def forward(q, qd, tau):
        M, b = _model(D, g, f, q, qd)
        return _solve(M, [tau[i] - b[i] for i in every], every)

    def torque(q, qd, v, a):
        M, b = _model(D, g, f, q, qd, v)
        return [sum(M[i][j] * a[j] for j in every) + b[i] for i in every]

    return Kernels(forward, torque)


def held_kernels(coupling, gravity_moments, friction, held: tuple[bool, ...]) -> HeldKernels:
    """The float kernels of the arm (as :func:`kernels`) with the joints of ``held`` locked.

    Parameters
    ----------
    coupling, gravity_moments, friction
        As for :func:`kernels`.
    held : tuple of bool, length n
        True where the joint's brake holds it.

    Returns
    -------
    HeldKernels
    """
    if len(held) != len(friction):
        raise ValueError(f"held names {len(held)} joints, the arm has {len(friction)}")
    D, g, f = _constants(coupling, gravity_moments, friction)
    free = [i for i, h in enumerate(held) if not h]
    locked = [i for i, h in enumerate(held) if h]

    model = partial(_model3_full, constants3(D, g, f)) if len(f) == 3 else partial(_model, D, g, f)

    def motion(q, qd, tau):
        M, b = model(q, qd)
        rhs = [tau[i] - b[i] for i in range(len(f))]
        return M, rhs, _solve(M, rhs, free)

    def forward(q, qd, tau):
        return motion(q, qd, tau)[2]

    def holding(q, qd, tau):
        M, rhs, x = motion(q, qd, tau)
        z = [0.0] * len(f)
        for i in locked:
            z[i] = sum(M[i][j] * x[j] for j in free) - rhs[i]
        return z

    return HeldKernels(forward, holding)


# ---------------------------------------------------------------------- three links, closed form


class Constants3(NamedTuple):
    """The constants of a 3-link arm's closed form (module docstring), floats: the upper
    triangle of D, the moments g β and the viscous coefficients f_v.  A named tuple:
    :func:`model3` unpacks it in one step."""

    D11: object
    D22: object
    D33: object
    D12: object
    D13: object
    D23: object
    g1: object
    g2: object
    g3: object
    f1: object
    f2: object
    f3: object


def constants3(D, g, f) -> Constants3:
    """:class:`Constants3` of ``D`` (n × n, read by [k][j]), ``g`` and ``f`` (length 3)."""
    return Constants3(D[0][0], D[1][1], D[2][2], D[0][1], D[0][2], D[1][2], *g, *f)


def model3(k: Constants3, q, qd, v=None, cos=math.cos, sin=math.sin) -> tuple:
    """(M₁₁, M₁₂, M₁₃, M₂₂, M₂₃, M₃₃, b₁, b₂, b₃) of a 3-link arm, Eq. (2.1) in closed form.

    b = C(q, q̇) w + F(q̇) + G(q) with w = q̇, or w = ``v`` (the regressor form, Property 4.1):
    with ω = L q̇ and W = L w the absolute rates, P₁₂ = D₁₂ sin q₂, P₁₃ = D₁₃ sin(q₂ + q₃) and
    P₂₃ = D₂₃ sin q₃ (so S₁₂ = −P₁₂, ...), the absolute-angle torques are
    t₁ = −P₁₂ ω₂W₂ − P₁₃ ω₃W₃ + g₁ cos φ₁, t₂ = P₁₂ ω₁W₁ − P₂₃ ω₃W₃ + g₂ cos φ₂,
    t₃ = P₁₃ ω₁W₁ + P₂₃ ω₂W₂ + g₃ cos φ₃, and b = Lᵀ t + f_v ∘ q̇.
    ``q``, ``qd``, ``v`` are sequences of three floats; ``cos`` and ``sin`` are bound as
    defaults only so that the hot path looks them up as locals.
    """
    D11, D22, D33, D12, D13, D23, g1, g2, g3, f1, f2, f3 = k
    q1, q2, q3 = q
    v1, v2, v3 = qd
    q23 = q2 + q3
    c2, c3, c23 = cos(q2), cos(q3), cos(q23)
    K12, K13, K23 = D12 * c2, D13 * c23, D23 * c3
    M23 = K23 + D33
    M22 = D22 + 2.0 * K23 + D33
    M13 = K13 + M23
    M12 = K12 + K13 + M22
    M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
    P12, P13, P23 = D12 * sin(q2), D13 * sin(q23), D23 * sin(q3)
    w1 = v1
    w2 = w1 + v2
    w3 = w2 + v3
    if v is None:
        x1, x2, x3 = w1 * w1, w2 * w2, w3 * w3
    else:
        W1 = v[0]
        W2 = W1 + v[1]
        x1, x2, x3 = w1 * W1, w2 * W2, w3 * (W2 + v[2])
    p2 = q1 + q2
    t3 = P13 * x1 + P23 * x2 + g3 * cos(p2 + q3)
    t23 = P12 * x1 - P23 * x3 + g2 * cos(p2) + t3
    t123 = g1 * cos(q1) - P12 * x2 - P13 * x3 + t23
    return M11, M12, M13, M22, M23, D33, t123 + f1 * v1, t23 + f2 * v2, t3 + f3 * v3


def solve3(M11, M12, M13, M22, M23, M33, r1, r2, r3) -> list:
    """x with M x = r for a symmetric positive definite 3×3 M (upper triangle given), by
    LDLᵀ written out: d₁ = M₁₁, l₂₁ = M₁₂/d₁, l₃₁ = M₁₃/d₁, d₂ = M₂₂ − l₂₁M₁₂,
    u₃₂ = M₂₃ − l₃₁M₁₂, l₃₂ = u₃₂/d₂, d₃ = M₃₃ − l₃₁M₁₃ − l₃₂u₃₂."""
    l21, l31 = M12 / M11, M13 / M11
    d2 = M22 - l21 * M12
    u32 = M23 - l31 * M12
    l32 = u32 / d2
    d3 = M33 - l31 * M13 - l32 * u32
    y2 = r2 - l21 * r1
    x3 = (r3 - l31 * r1 - l32 * y2) / d3
    x2 = y2 / d2 - l32 * x3
    return [r1 / M11 - l21 * x2 - l31 * x3, x2, x3]


def forward3_scalars(k: Constants3, cos=math.cos, sin=math.sin) -> Callable:
    """``forward(q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (q̈₁, q̈₂, q̈₃)`` of a 3-link arm with
    the constants ``k``: q̈ = M⁻¹ (τ − b) with M and b of :func:`model3` (w = q̇), solved as
    in :func:`solve3`, both written out here (M is symmetric positive definite).  One
    function over the constants bound in its closure, on the nine floats as arguments, so that
    the RK4 step of ``runtime.integration`` passes its stage values without building or
    unpacking sequences or nesting calls."""
    D11, D22, D33, D12, D13, D23, g1, g2, g3, f1, f2, f3 = k

    def forward(q1, q2, q3, v1, v2, v3, t1, t2, t3):
        q23 = q2 + q3
        c2, c3, c23 = cos(q2), cos(q3), cos(q23)
        K12, K13, K23 = D12 * c2, D13 * c23, D23 * c3
        M23 = K23 + D33
        M22 = D22 + 2.0 * K23 + D33
        M13 = K13 + M23
        M12 = K12 + K13 + M22
        M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
        P12, P13, P23 = D12 * sin(q2), D13 * sin(q23), D23 * sin(q3)
        w2 = v1 + v2
        w3 = w2 + v3
        x1, x2, x3 = v1 * v1, w2 * w2, w3 * w3
        p2 = q1 + q2
        s3 = P13 * x1 + P23 * x2 + g3 * cos(p2 + q3)
        s23 = P12 * x1 - P23 * x3 + g2 * cos(p2) + s3
        r1 = t1 - (g1 * cos(q1) - P12 * x2 - P13 * x3 + s23 + f1 * v1)
        r2 = t2 - (s23 + f2 * v2)
        r3 = t3 - (s3 + f3 * v3)
        l21, l31 = M12 / M11, M13 / M11
        d2 = M22 - l21 * M12
        u32 = M23 - l31 * M12
        l32 = u32 / d2
        d3 = D33 - l31 * M13 - l32 * u32
        y2 = r2 - l21 * r1
        a3 = (r3 - l31 * r1 - l32 * y2) / d3
        a2 = y2 / d2 - l32 * a3
        return r1 / M11 - l21 * a2 - l31 * a3, a2, a3

    return forward


def rk4_forward3(k: Constants3, cos=math.cos, sin=math.sin) -> Callable:
    """``step(fallback, h, q, qd, u, d0, d_half, d1) -> (q⁺, q̇⁺, finite)``: the classical RK4
    step of ``runtime.integration.rk4_step3_scalars`` with :func:`forward3_scalars`'s body
    written into each of its four stages, the same operations in the same order (so the same
    bits), without the four calls, their nine arguments and their returned tuples.

    Stage i evaluates q̈ = M⁻¹ (τ − b) of Eq. (2.1) at its stage state (the module
    docstring's closed form, the LDLᵀ solve of :func:`solve3`) with the torque u plus the
    disturbance at the start (``d0``), middle (``d_half``) or end (``d1``) of the step; then
    x⁺ = x + h/6 (k1 + 2 k2 + 2 k3 + k4).  Where ``math`` refuses a non-finite value
    (ValueError, ArithmeticError) the step is taken again by ``runtime.integration``'s
    sequence step with ``fallback(q, qd, tau)``, as ``rk4_step3_scalars`` does; ``finite`` is
    tested by Σ 0·x over the new state, as there.
    """
    D11, D22, D33, D12, D13, D23, g1, g2, g3, f1, f2, f3 = k
    general = rk4_step(3)

    def step(fallback, h, q, qd, u, d0, dm, d1):
        try:
            half, sixth = 0.5 * h, h / 6.0
            q1, q2, q3 = q
            v1, v2, v3 = qd
            u1, u2, u3 = u
            # k1: the state (q, q̇) and τ₀
            t1, t2, t3 = u1 + d0[0], u2 + d0[1], u3 + d0[2]
            q23 = q2 + q3
            c2, c3, c23 = cos(q2), cos(q3), cos(q23)
            K12, K13, K23 = D12 * c2, D13 * c23, D23 * c3
            M23 = K23 + D33
            M22 = D22 + 2.0 * K23 + D33
            M13 = K13 + M23
            M12 = K12 + K13 + M22
            M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
            P12, P13, P23 = D12 * sin(q2), D13 * sin(q23), D23 * sin(q3)
            w2 = v1 + v2
            w3 = w2 + v3
            x1, x2, x3 = v1 * v1, w2 * w2, w3 * w3
            p2 = q1 + q2
            s3 = P13 * x1 + P23 * x2 + g3 * cos(p2 + q3)
            s23 = P12 * x1 - P23 * x3 + g2 * cos(p2) + s3
            r1 = t1 - (g1 * cos(q1) - P12 * x2 - P13 * x3 + s23 + f1 * v1)
            r2 = t2 - (s23 + f2 * v2)
            r3 = t3 - (s3 + f3 * v3)
            l21, l31 = M12 / M11, M13 / M11
            e2_ = M22 - l21 * M12
            u32 = M23 - l31 * M12
            l32 = u32 / e2_
            e3_ = D33 - l31 * M13 - l32 * u32
            y2_ = r2 - l21 * r1
            a3 = (r3 - l31 * r1 - l32 * y2_) / e3_
            a2 = y2_ / e2_ - l32 * a3
            a1 = r1 / M11 - l21 * a2 - l31 * a3
            # k2: (q + h/2 q̇, V = q̇ + h/2 a) and τ½
            m1, m2, m3 = u1 + dm[0], u2 + dm[1], u3 + dm[2]
            V1, V2, V3 = v1 + half * a1, v2 + half * a2, v3 + half * a3
            z1, z2, z3 = q1 + half * v1, q2 + half * v2, q3 + half * v3
            q23 = z2 + z3
            c2, c3, c23 = cos(z2), cos(z3), cos(q23)
            K12, K13, K23 = D12 * c2, D13 * c23, D23 * c3
            M23 = K23 + D33
            M22 = D22 + 2.0 * K23 + D33
            M13 = K13 + M23
            M12 = K12 + K13 + M22
            M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
            P12, P13, P23 = D12 * sin(z2), D13 * sin(q23), D23 * sin(z3)
            w2 = V1 + V2
            w3 = w2 + V3
            x1, x2, x3 = V1 * V1, w2 * w2, w3 * w3
            p2 = z1 + z2
            s3 = P13 * x1 + P23 * x2 + g3 * cos(p2 + z3)
            s23 = P12 * x1 - P23 * x3 + g2 * cos(p2) + s3
            r1 = m1 - (g1 * cos(z1) - P12 * x2 - P13 * x3 + s23 + f1 * V1)
            r2 = m2 - (s23 + f2 * V2)
            r3 = m3 - (s3 + f3 * V3)
            l21, l31 = M12 / M11, M13 / M11
            e2_ = M22 - l21 * M12
            u32 = M23 - l31 * M12
            l32 = u32 / e2_
            e3_ = D33 - l31 * M13 - l32 * u32
            y2_ = r2 - l21 * r1
            b3 = (r3 - l31 * r1 - l32 * y2_) / e3_
            b2 = y2_ / e2_ - l32 * b3
            b1 = r1 / M11 - l21 * b2 - l31 * b3
            # k3: (q + h/2 V, W = q̇ + h/2 b) and τ½
            W1, W2, W3 = v1 + half * b1, v2 + half * b2, v3 + half * b3
            z1, z2, z3 = q1 + half * V1, q2 + half * V2, q3 + half * V3
            q23 = z2 + z3
            c2, c3, c23 = cos(z2), cos(z3), cos(q23)
            K12, K13, K23 = D12 * c2, D13 * c23, D23 * c3
            M23 = K23 + D33
            M22 = D22 + 2.0 * K23 + D33
            M13 = K13 + M23
            M12 = K12 + K13 + M22
            M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
            P12, P13, P23 = D12 * sin(z2), D13 * sin(q23), D23 * sin(z3)
            w2 = W1 + W2
            w3 = w2 + W3
            x1, x2, x3 = W1 * W1, w2 * w2, w3 * w3
            p2 = z1 + z2
            s3 = P13 * x1 + P23 * x2 + g3 * cos(p2 + z3)
            s23 = P12 * x1 - P23 * x3 + g2 * cos(p2) + s3
            r1 = m1 - (g1 * cos(z1) - P12 * x2 - P13 * x3 + s23 + f1 * W1)
            r2 = m2 - (s23 + f2 * W2)
            r3 = m3 - (s3 + f3 * W3)
            l21, l31 = M12 / M11, M13 / M11
            e2_ = M22 - l21 * M12
            u32 = M23 - l31 * M12
            l32 = u32 / e2_
            e3_ = D33 - l31 * M13 - l32 * u32
            y2_ = r2 - l21 * r1
            c3_ = (r3 - l31 * r1 - l32 * y2_) / e3_
            c2_ = y2_ / e2_ - l32 * c3_
            c1 = r1 / M11 - l21 * c2_ - l31 * c3_
            # k4: (q + h W, U = q̇ + h c) and τ₁
            U1, U2, U3 = v1 + h * c1, v2 + h * c2_, v3 + h * c3_
            z1, z2, z3 = q1 + h * W1, q2 + h * W2, q3 + h * W3
            t1, t2, t3 = u1 + d1[0], u2 + d1[1], u3 + d1[2]
            q23 = z2 + z3
            c2, c3, c23 = cos(z2), cos(z3), cos(q23)
            K12, K13, K23 = D12 * c2, D13 * c23, D23 * c3
            M23 = K23 + D33
            M22 = D22 + 2.0 * K23 + D33
            M13 = K13 + M23
            M12 = K12 + K13 + M22
            M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
            P12, P13, P23 = D12 * sin(z2), D13 * sin(q23), D23 * sin(z3)
            w2 = U1 + U2
            w3 = w2 + U3
            x1, x2, x3 = U1 * U1, w2 * w2, w3 * w3
            p2 = z1 + z2
            s3 = P13 * x1 + P23 * x2 + g3 * cos(p2 + z3)
            s23 = P12 * x1 - P23 * x3 + g2 * cos(p2) + s3
            r1 = t1 - (g1 * cos(z1) - P12 * x2 - P13 * x3 + s23 + f1 * U1)
            r2 = t2 - (s23 + f2 * U2)
            r3 = t3 - (s3 + f3 * U3)
            l21, l31 = M12 / M11, M13 / M11
            e2_ = M22 - l21 * M12
            u32 = M23 - l31 * M12
            l32 = u32 / e2_
            e3_ = D33 - l31 * M13 - l32 * u32
            y2_ = r2 - l21 * r1
            e3 = (r3 - l31 * r1 - l32 * y2_) / e3_
            e2 = y2_ / e2_ - l32 * e3
            e1 = r1 / M11 - l21 * e2 - l31 * e3
        except (ValueError, ArithmeticError):
            return general(fallback, h, q, qd, u, d0, dm, d1)
        x1, x2, x3 = q1 + sixth * (v1 + 2.0 * V1 + 2.0 * W1 + U1), \
            q2 + sixth * (v2 + 2.0 * V2 + 2.0 * W2 + U2), q3 + sixth * (v3 + 2.0 * V3 + 2.0 * W3 + U3)
        y1, y2, y3 = v1 + sixth * (a1 + 2.0 * b1 + 2.0 * c1 + e1), \
            v2 + sixth * (a2 + 2.0 * b2 + 2.0 * c2_ + e2), v3 + sixth * (a3 + 2.0 * b3 + 2.0 * c3_ + e3)
        return [x1, x2, x3], [y1, y2, y3], \
            0.0 * x1 + 0.0 * x2 + 0.0 * x3 + 0.0 * y1 + 0.0 * y2 + 0.0 * y3 == 0.0

    return step


def inverse3_scalars(k: Constants3, cos=math.cos, sin=math.sin) -> Callable:
    """``inverse(q1, q2, q3, v1, v2, v3, a1, a2, a3) -> [τ₁, τ₂, τ₃]`` of a 3-link arm with the
    constants ``k``: the inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + F(q̇) + G(q), Eq. (2.1),
    with M and b as :func:`model3` forms them for w = q̇ and the rows of :func:`_torque3`,
    written out on the nine floats as arguments: the same operations in the same order, so
    the same bits as ``_torque3(k, q, qd, qd, qdd)`` (there W₁ = q̇₁ and W₂ = q̇₁ + q̇₂ are the
    absolute rates ω₁, ω₂ themselves).  Without the calls, the constants' unpacking and the
    tuple of nine that :func:`model3` returns, for the computed-torque law of Chap. 2."""
    D11, D22, D33, D12, D13, D23, g1, g2, g3, f1, f2, f3 = k

    def inverse(q1, q2, q3, v1, v2, v3, a1, a2, a3):
        q23 = q2 + q3
        c2, c3, c23 = cos(q2), cos(q3), cos(q23)
        K12, K13, K23 = D12 * c2, D13 * c23, D23 * c3
        M23 = K23 + D33
        M22 = D22 + 2.0 * K23 + D33
        M13 = K13 + M23
        M12 = K12 + K13 + M22
        M11 = D11 + 2.0 * K12 + 2.0 * K13 + M22
        P12, P13, P23 = D12 * sin(q2), D13 * sin(q23), D23 * sin(q3)
        w2 = v1 + v2
        w3 = w2 + v3
        x1, x2, x3 = v1 * v1, w2 * w2, w3 * w3
        p2 = q1 + q2
        t3 = P13 * x1 + P23 * x2 + g3 * cos(p2 + q3)
        t23 = P12 * x1 - P23 * x3 + g2 * cos(p2) + t3
        t123 = g1 * cos(q1) - P12 * x2 - P13 * x3 + t23
        return [M11 * a1 + M12 * a2 + M13 * a3 + (t123 + f1 * v1),
                M12 * a1 + M22 * a2 + M23 * a3 + (t23 + f2 * v2),
                M13 * a1 + M23 * a2 + D33 * a3 + (t3 + f3 * v3)]

    return inverse


def _forward3(scalars: Callable, q, qd, tau) -> list:
    """q̈ = M⁻¹ (τ − b) of a 3-link arm on sequences (:func:`forward3_scalars`)."""
    return list(scalars(q[0], q[1], q[2], qd[0], qd[1], qd[2], tau[0], tau[1], tau[2]))


def _torque3(k: Constants3, q, qd, v, a) -> list:
    """M(q) a + C(q, q̇) v + F(q̇) + G(q) of a 3-link arm (:func:`model3`)."""
    M11, M12, M13, M22, M23, M33, b1, b2, b3 = model3(k, q, qd, v)
    a1, a2, a3 = a
    return [M11 * a1 + M12 * a2 + M13 * a3 + b1,
            M12 * a1 + M22 * a2 + M23 * a3 + b2,
            M13 * a1 + M23 * a2 + M33 * a3 + b3]


def _model3_full(k: Constants3, q, qd):
    """M (full, lists) and b of :func:`model3`, in the form of ``_model``."""
    M11, M12, M13, M22, M23, M33, b1, b2, b3 = model3(k, q, qd)
    return [[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]], [b1, b2, b3]


def regressor3(l1: float, l2: float, gravity: float, q, qd, v, a, cos=math.cos,
               sin=math.sin) -> list[list[float]]:
    """The regressor Y(q, q̇, v, a) of Property 4.1 / Eq. (4.1) of a 3-link arm on floats,
    rows of the columns (δ₁, β₁, f₁, δ₂, β₂, f₂, δ₃, β₃, f₃).

    With φ = L q, ω = L q̇, W = L v, A = L a (absolute angles, rates and accelerations) and
    c_kj = cos(φ_k − φ_j) A_j + sin(φ_k − φ_j) ω_j W_j, the absolute-angle torque of link k is
    t_k = δ_k A_k + Σ_{j≠k} l_min(k,j) β_max(k,j) c_kj + g β_k cos φ_k, so ∂t_k/∂β_m is
    l_k c_km above the diagonal (k < m) and F_m = Σ_{j<m} l_j c_mj + g cos φ_m on it; τ = Lᵀ t
    + f_v ∘ q̇ sums each column from its row down.  ``l1``, ``l2`` are the first two link
    lengths (m), ``gravity`` g (m/s²); the arguments are sequences of three floats.
    """
    q1, q2, q3 = q
    w1 = qd[0]
    w2 = w1 + qd[1]
    w3 = w2 + qd[2]
    W1 = v[0]
    W2 = W1 + v[1]
    W3 = W2 + v[2]
    A1 = a[0]
    A2 = A1 + a[1]
    A3 = A2 + a[2]
    q23 = q2 + q3
    c2, c3, c23 = cos(q2), cos(q3), cos(q23)
    s2, s3, s23 = sin(q2), sin(q3), sin(q23)
    x1, x2, x3 = w1 * W1, w2 * W2, w3 * W3
    p2 = q1 + q2
    F1 = gravity * cos(q1)
    F2 = l1 * (c2 * A1 + s2 * x1) + gravity * cos(p2)
    F3 = l1 * (c23 * A1 + s23 * x1) + l2 * (c3 * A2 + s3 * x2) + gravity * cos(p2 + q3)
    U12 = l1 * (c2 * A2 - s2 * x2)                   # l₁ c₁₂: sin(φ₁ − φ₂) = −sin q₂
    U13 = l1 * (c23 * A3 - s23 * x3)
    U23 = l2 * (c3 * A3 - s3 * x3)
    B3 = U23 + F3
    return [[A1, F1, qd[0], A2, U12 + F2, 0.0, A3, U13 + B3, 0.0],
            [0.0, 0.0, 0.0, A2, F2, qd[1], A3, B3, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, A3, F3, qd[2]]]
