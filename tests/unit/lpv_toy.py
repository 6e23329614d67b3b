"""The toy second-order LPV plant the state- and output-feedback LPV tests share.

ẋ = [[0, 1], [-1 - ρ, -0.2 + 0.5ρ]] x + B1 w + [0; 1 + 0.8ρ] u, z = [x; u], ρ ∈ [-0.8, 0.8]
on 5 points, X (and Y) on the basis {1, ρ}.  State feedback: w enters as [1; 0].  Output
feedback: x1 is measured with noise, y = x1 + 0.5 w2, and w1 enters as before.
"""

import numpy as np

from synth.lpv import LPVProblem, tensor_grid


def lpv_problem(rate: float, output_feedback: bool) -> LPVProblem:
    def plant(pts):
        r = pts[:, 0]
        A = np.zeros((len(r), 2, 2))
        A[:, 0, 1] = 1.0
        A[:, 1, 0] = -1.0 - r
        A[:, 1, 1] = -0.2 + 0.5 * r
        B2 = np.zeros((len(r), 2, 1))
        B2[:, 1, 0] = 1.0 + 0.8 * r
        p = dict(A=A, B1=np.array([[1.0], [0.0]]), B2=B2,
                 C1=np.vstack([np.eye(2), np.zeros((1, 2))]), D12=np.array([[0.0], [0.0], [1.0]]))
        if output_feedback:
            p.update(B1=np.array([[1.0, 0.0], [0.0, 0.0]]), C2=np.array([[1.0, 0.0]]),
                     D21=np.array([[0.0, 0.5]]))
        return p

    def basis(pts):
        phi = np.column_stack([np.ones(len(pts)), pts[:, 0]])
        d = np.zeros((len(pts), 2, 1))
        d[:, 1, 0] = 1.0
        return phi, d

    return LPVProblem(("rho",), tensor_grid([[-0.8, 0.8]], 5), [[-rate, rate]], plant, basis)
