"""One classical RK4 step of a mechanical system on Python floats, for n joints.

``runtime.sim.run`` integrates q̈ = f(q, q̇, τ) with the applied torque held over the step and
the disturbance sampled at its start, middle and end.  With k1..k4 the stage slopes,

    k1 = (q̇, f(q, q̇, τ₀)),
    k2 = (q̇ + h/2 k1_a, f(q + h/2 k1_v, q̇ + h/2 k1_a, τ½)),
    k3 = (q̇ + h/2 k2_a, f(q + h/2 k2_v, q̇ + h/2 k2_a, τ½)),
    k4 = (q̇ + h k3_a,   f(q + h k3_v,   q̇ + h k3_a,   τ₁)),
    x⁺ = x + h/6 (k1 + 2 k2 + 2 k3 + k4),

in the same order of floating-point operations as the numpy expressions it replaced, so the
result is the same to the last bit for the same f.  For a 3-joint arm the step costs
a few microseconds, where small numpy arrays cost several times that; for n = 3 the step is
written out on scalars (:func:`_step3`, the same expressions entry by entry, so the same bits
as the general step), and :func:`rk4_step3_scalars` passes the stage values to a kernel that
takes the nine floats as arguments (``runtime.robots.planar_kernels.forward3_scalars``).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np


def rk4_step(n: int) -> Callable:
    """``step(f, h, q, qd, u, d0, d_half, d1) -> (q⁺, q̇⁺, finite)`` for n joints.

    ``f(q, qd, tau)`` returns the n accelerations (a sequence of floats); ``u`` is the
    applied torque and ``d0``, ``d_half``, ``d1`` the disturbance at the start, middle and
    end of the step (all sequences of n floats).  ``finite`` is whether every entry of q⁺
    and q̇⁺ is finite.
    """
    return _step3 if n == 3 else _general_step(n)


def _general_step(n: int) -> Callable:
    """The step of :func:`rk4_step` for any n, by list comprehensions over the joints."""
    r = range(n)

    def step(f, h, q, qd, u, d0, dm, d1):
        half, sixth = 0.5 * h, h / 6.0
        a = f(q, qd, [u[i] + d0[i] for i in r])
        tm = [u[i] + dm[i] for i in r]
        V = [qd[i] + half * a[i] for i in r]
        b = f([q[i] + half * qd[i] for i in r], V, tm)
        W = [qd[i] + half * b[i] for i in r]
        c = f([q[i] + half * V[i] for i in r], W, tm)
        U = [qd[i] + h * c[i] for i in r]
        e = f([q[i] + h * W[i] for i in r], U, [u[i] + d1[i] for i in r])
        qn = [q[i] + sixth * (qd[i] + 2.0 * V[i] + 2.0 * W[i] + U[i]) for i in r]
        vn = [qd[i] + sixth * (a[i] + 2.0 * b[i] + 2.0 * c[i] + e[i]) for i in r]
        return qn, vn, all(math.isfinite(x) for x in qn) and all(math.isfinite(x) for x in vn)

    return step


def _step3(f, h, q, qd, u, d0, dm, d1):
    """:func:`rk4_step` written out for three joints (the same operations, entry by entry).

    ``finite`` is tested by Σ 0·x over the new state: 0·x is ±0 for a finite x and NaN for
    an infinite or NaN one, and the sum never overflows.
    """
    half, sixth = 0.5 * h, h / 6.0
    q1, q2, q3 = q
    v1, v2, v3 = qd
    u1, u2, u3 = u
    a1, a2, a3 = f(q, qd, (u1 + d0[0], u2 + d0[1], u3 + d0[2]))
    tm = (u1 + dm[0], u2 + dm[1], u3 + dm[2])
    V1, V2, V3 = v1 + half * a1, v2 + half * a2, v3 + half * a3
    b1, b2, b3 = f((q1 + half * v1, q2 + half * v2, q3 + half * v3), (V1, V2, V3), tm)
    W1, W2, W3 = v1 + half * b1, v2 + half * b2, v3 + half * b3
    c1, c2, c3 = f((q1 + half * V1, q2 + half * V2, q3 + half * V3), (W1, W2, W3), tm)
    U1, U2, U3 = v1 + h * c1, v2 + h * c2, v3 + h * c3
    e1, e2, e3 = f((q1 + h * W1, q2 + h * W2, q3 + h * W3), (U1, U2, U3),
                   (u1 + d1[0], u2 + d1[1], u3 + d1[2]))
    qn = [q1 + sixth * (v1 + 2.0 * V1 + 2.0 * W1 + U1), q2 + sixth * (v2 + 2.0 * V2 + 2.0 * W2 + U2),
          q3 + sixth * (v3 + 2.0 * V3 + 2.0 * W3 + U3)]
    vn = [v1 + sixth * (a1 + 2.0 * b1 + 2.0 * c1 + e1), v2 + sixth * (a2 + 2.0 * b2 + 2.0 * c2 + e2),
          v3 + sixth * (a3 + 2.0 * b3 + 2.0 * c3 + e3)]
    x1, x2, x3 = qn
    y1, y2, y3 = vn
    return qn, vn, 0.0 * x1 + 0.0 * x2 + 0.0 * x3 + 0.0 * y1 + 0.0 * y2 + 0.0 * y3 == 0.0


def rk4_step3_scalars(forward: Callable) -> Callable:
    """``step(fallback, h, q, qd, u, d0, d_half, d1) -> (q⁺, q̇⁺, finite)``: :func:`_step3`
    with ``forward(q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3)`` as the model, the same
    operations in the same order.

    Where ``forward`` raises ValueError or ArithmeticError (``math`` refusing a non-finite
    value) the step is taken again by :func:`_step3` with ``fallback(q, qd, tau)``, a model
    equal to ``forward`` wherever ``forward`` gives a result: its stages before the one that
    raised are the same, so the step is what :func:`_step3` with ``fallback`` gives.
    """
    def step(fallback, h, q, qd, u, d0, dm, d1):
        try:
            half, sixth = 0.5 * h, h / 6.0
            q1, q2, q3 = q
            v1, v2, v3 = qd
            u1, u2, u3 = u
            a1, a2, a3 = forward(q1, q2, q3, v1, v2, v3, u1 + d0[0], u2 + d0[1], u3 + d0[2])
            m1, m2, m3 = u1 + dm[0], u2 + dm[1], u3 + dm[2]
            V1, V2, V3 = v1 + half * a1, v2 + half * a2, v3 + half * a3
            b1, b2, b3 = forward(q1 + half * v1, q2 + half * v2, q3 + half * v3, V1, V2, V3, m1, m2, m3)
            W1, W2, W3 = v1 + half * b1, v2 + half * b2, v3 + half * b3
            c1, c2, c3 = forward(q1 + half * V1, q2 + half * V2, q3 + half * V3, W1, W2, W3, m1, m2, m3)
            U1, U2, U3 = v1 + h * c1, v2 + h * c2, v3 + h * c3
            e1, e2, e3 = forward(q1 + h * W1, q2 + h * W2, q3 + h * W3, U1, U2, U3,
                                 u1 + d1[0], u2 + d1[1], u3 + d1[2])
        except (ValueError, ArithmeticError):
            return _step3(fallback, h, q, qd, u, d0, dm, d1)
        x1, x2, x3 = q1 + sixth * (v1 + 2.0 * V1 + 2.0 * W1 + U1), q2 + sixth * (v2 + 2.0 * V2 + 2.0 * W2 + U2), \
            q3 + sixth * (v3 + 2.0 * V3 + 2.0 * W3 + U3)
        y1, y2, y3 = v1 + sixth * (a1 + 2.0 * b1 + 2.0 * c1 + e1), v2 + sixth * (a2 + 2.0 * b2 + 2.0 * c2 + e2), \
            v3 + sixth * (a3 + 2.0 * b3 + 2.0 * c3 + e3)
        return [x1, x2, x3], [y1, y2, y3], \
            0.0 * x1 + 0.0 * x2 + 0.0 * x3 + 0.0 * y1 + 0.0 * y2 + 0.0 * y3 == 0.0

    return step


def rk4_batch_step(f, h, x, u0, u_half, u1):
    """One RK4 step of many runs at once: ``x`` is the stacked state [q; q̇] of shape (2n, R)
    (one column per run) and ``f(q, qd, tau)`` returns q̈ of shape (n, R).

    With K1 = [q̇; a], the stage states X + h/2 K1 = [q + h/2 q̇; V], X + h/2 K2 = [q + h/2 V; W]
    and X + h K3 = [q + h W; U] hold in their lower halves the velocities V, W, U of the
    general step, so the operations per entry are those of :func:`rk4_step` (numpy arrays,
    where ``u0``, ``u_half``, ``u1`` are the applied torque plus the disturbance at the
    stage times, (n, R) or (n, 1)).
    """
    n = x.shape[0] // 2
    half, sixth = 0.5 * h, h / 6.0
    q, qd = x[:n], x[n:]
    k1 = np.concatenate((qd, f(q, qd, u0)))
    xb = x + half * k1
    k2 = np.concatenate((xb[n:], f(xb[:n], xb[n:], u_half)))
    xc = x + half * k2
    k3 = np.concatenate((xc[n:], f(xc[:n], xc[n:], u_half)))
    xd = x + h * k3
    k4 = np.concatenate((xd[n:], f(xd[:n], xd[n:], u1)))
    return x + sixth * (k1 + 2 * k2 + 2 * k3 + k4)
