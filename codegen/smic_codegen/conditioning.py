"""Conditioning of the task Jacobian, symbolically: the smallest singular value on CasADi SX.

The slow law's damped pseudo-inverse ``J^T (J J^T + k_m I)^-1`` (docs/method.md (24)) delivers, in the
worst direction, only the fraction ``r = s^2 / (s^2 + k_m)`` of the commanded task motion, with
``s = sigma_min(J)`` over the primary task rows.  :func:`sigma_min_primary` gives ``s`` for the
recorded channel ``jac.sigma_min``; the core stops a run when ``r < sim.min_dls_ratio``.

The eigenvalue is computed by a fixed number of cyclic Jacobi sweeps, unrolled into the
expression graph: branch-free (``if_else`` selects, it does not jump), no library calls, and
robust for any symmetric matrix (Jacobi converges for every one, quadratically in the end).
Measured on random, near-singular (singular values down to 1e-8), clustered and badly scaled
matrices: the error in ``lambda_min`` after the sweeps of :func:`jacobi_sweeps` is below
1e-14 ``||A||_2`` for m <= 5 (one sweep is exact for m = 2).
"""

from __future__ import annotations

import casadi as ca


def jacobi_sweeps(m: int) -> int:
    """Cyclic Jacobi sweeps unrolled for an m x m matrix.

    One rotation diagonalises a 2 x 2 matrix.  For 3 <= m <= 5, 3,000 matrices per size
    (random, near-singular, clustered and row-scaled) reached an error below 1e-12 ||A|| after
    m sweeps and full precision (~1e-15 ||A||) after m + 1, the count used
    (``tests/test_jacobian_status.py`` checks it).
    """
    return 1 if m <= 2 else m + 1


def symmetric_min_eigenvalue(A: ca.SX, sweeps: int | None = None) -> ca.SX:
    """Smallest eigenvalue of a small symmetric matrix ``A`` (m x m) by unrolled Jacobi sweeps.

    Parameters
    ----------
    A : SX (m, m)
        Symmetric; only the upper triangle is read.
    sweeps : int, optional
        Cyclic sweeps (default :func:`jacobi_sweeps`).

    Returns
    -------
    SX (1, 1)
        ``min_i diag(R^T A R)_i`` after the rotations ``R``: ``lambda_min(A)`` to about
        ``1e-14 ||A||`` (absolute), see the module docstring.
    """
    m = A.shape[0]
    if m == 1:
        return A[0, 0]
    sweeps = jacobi_sweeps(m) if sweeps is None else sweeps
    a = [[A[min(i, j), max(i, j)] for j in range(m)] for i in range(m)]
    for _ in range(sweeps):
        for p in range(m - 1):
            for q in range(p + 1, m):
                apq = a[p][q]
                zero = apq == 0
                # Rutishauser's rotation: t = tan(theta), |theta| <= pi/4, from
                # tau = (a_qq - a_pp) / (2 a_pq); a_pq = 0 means nothing to rotate (t = 0; the
                # guarded denominator keeps inf/nan out of the unselected branch)
                tau = (a[q][q] - a[p][p]) / (2 * ca.if_else(zero, 1, apq))
                sgn = ca.if_else(tau >= 0, 1, -1)
                t = ca.if_else(zero, 0, sgn / (ca.fabs(tau) + ca.sqrt(1 + tau * tau)))
                c = 1 / ca.sqrt(1 + t * t)
                s = t * c
                app, aqq = a[p][p] - t * apq, a[q][q] + t * apq
                for r in range(m):
                    if r in (p, q):
                        continue
                    arp, arq = a[r][p], a[r][q]
                    a[r][p] = a[p][r] = c * arp - s * arq
                    a[r][q] = a[q][r] = s * arp + c * arq
                a[p][p], a[q][q] = app, aqq
                a[p][q] = a[q][p] = ca.SX(0)
    lam = a[0][0]
    for i in range(1, m):
        lam = ca.fmin(lam, a[i][i])
    return lam


def sigma_min_primary(J: ca.SX, w_secondary: ca.SX) -> ca.SX:
    """Smallest singular value of the task Jacobian over the primary rows (``jac.sigma_min``).

    Parameters
    ----------
    J : SX (m, nslow)
        Task Jacobian w.r.t. the slow velocities, as the slow law uses it (controller's model
        at y_k).
    w_secondary : SX (m,)
        1 for a task row demoted to the null space, 0 for a primary row.

    Returns
    -------
    SX (1, 1)
        ``sqrt(lambda_min(A))`` with ``A = W J J^T W + c (I - W)``, ``W = diag(1 - w_secondary)``
        and ``c = trace(W J J^T W) + 1``: for rows with w in {0, 1} the eigenvalues of A are
        those of the primary block of ``J J^T`` and ``c`` (larger than all of them) once per
        demoted row, so demoted rows do not count.  SI values in mixed units (rows in m or rad,
        columns per m/s or rad/s), the same numbers the damping ``k_m`` is added to.  Rounding
        may make ``lambda_min`` of a singular block a tiny negative number: clipped at 0.
    """
    Jp = ca.mtimes(ca.diag(1 - w_secondary), J)
    G = ca.mtimes(Jp, Jp.T)
    A = G + (ca.trace(G) + 1) * ca.diag(w_secondary)
    return ca.sqrt(ca.fmax(symmetric_min_eigenvalue(A), 0))
