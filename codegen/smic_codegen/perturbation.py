"""Singular-perturbation split of the flexible-base dynamics (docs/method.md §1.2–§1.5).

Given the full model ``M(X) Xdd + C Xd + G + [f_s(y - u_r) + damper; 0] = [0; tau] + Q_c`` with
``X = [y; Theta]``, this module builds the pieces the controller and the analysis need:

* compliance ``mu = K^-1`` and the scale ``eps = mu^(1/2)`` (scalar square root; the symmetric
  principal root for a matrix, erratum E-6),
* the block inverse ``H = M^-1`` (``H11``, ``H12``) from the Schur complement,
* the slow model (8): ``Mhat = M22(u_r, Theta)``, ``Chat Thetad + Ghat`` (y = u_r, yd = u_r_dot),
* the quasi-steady spring force (7'): ``Zbar1 = Q_c1 - M11 u_r_dd - M12 Theta_dd - [C Xd]_1 - G1``
  with ``Xd = [u_r_dot; Thetad]``.
"""

from __future__ import annotations

import casadi as ca

from .mechanics import ldl_solve, spd_inverse


def blocks(A: ca.SX, ny: int):
    """Partition ``A`` into ``A11 (ny, ny), A12, A21, A22``."""
    n = A.shape[0]
    return A[:ny, :ny], A[:ny, ny:n], A[ny:n, :ny], A[ny:n, ny:n]


def fast_matrices(M: ca.SX, ny: int):
    """Return ``(H11, H12)``, the fast partitions of ``H = M^-1`` via the Schur complement.

    ``H11 = (M11 - M12 M22^-1 M21)^-1`` (S3) and ``H12 = -H11 M12 M22^-1`` (S2).
    """
    M11, M12, M21, M22 = blocks(M, ny)
    M22inv_M21 = ldl_solve(M22, M21)
    S = M11 - ca.mtimes(M12, M22inv_M21)
    H11 = spd_inverse(S)
    H12 = -ca.mtimes(H11, ldl_solve(M22, M12.T).T)
    return H11, H12


def sqrtm_spd(A: ca.SX, iterations: int = 8) -> ca.SX:
    """Symmetric principal square root of a small SPD matrix (docs/method.md §1.2, erratum E-6).

    Scalar: ``sqrt``.  Matrix: Newton's iteration ``X <- (X + X^-1 A)/2`` from
    ``X0 = sqrt(tr(A)/n) I``.  Every iterate is a polynomial in A, so it commutes with A and stays
    symmetric; convergence is quadratic once the eigenvalue spread is moderate (the fixed count
    covers condition numbers up to about 1e3 to round-off; checked in the tests).
    """
    n = A.shape[0]
    if n == 1:
        return ca.sqrt(A)
    X = ca.sqrt(ca.trace(A) / n) * ca.SX.eye(n)
    for _ in range(iterations):
        X = 0.5 * (X + ca.solve(X, A))
        X = 0.5 * (X + X.T)  # remove round-off asymmetry
    return X


def compliance_and_scale(K: ca.SX):
    """Return ``(mu, eps)`` with ``mu = K^-1`` and ``eps = mu^(1/2)`` (symmetric root)."""
    mu = spd_inverse(K)
    return mu, sqrtm_spd(mu)
