"""Controller design formulas of docs/method.md (§1.6, §1.7, §1.9), used to pack the controller.

These are the only places where the compensator gains (18), the sliding gains and the fast-law
design rule are computed; the generated closed loop receives their results.
"""

from __future__ import annotations

import numpy as np


def compensator_gains(M_m, B_m, K_m, K_f, F1, F2, A):
    """Compensator gains K1, K2, K3 of (18) for general (non-commuting) matrices.

    ``K1 = F2^-1 M_m^-1 K_m + A F2^-1 F1``, ``K2 = F2^-1 M_m^-1 B_m - F2^-1 F1 + A F2^-1``,
    ``K3 = F2^-1 M_m^-1 K_f``.  With them, (17) equals ``M_m^-1`` times the target impedance (13).

    Parameters
    ----------
    M_m, B_m, K_m, K_f, F1, F2, A : array (m, m)

    Returns
    -------
    K1, K2, K3 : array (m, m)
    """
    F2i = np.linalg.inv(F2)
    Mmi = np.linalg.inv(M_m)
    K1 = F2i @ Mmi @ K_m + A @ F2i @ F1
    K2 = F2i @ Mmi @ B_m - F2i @ F1 + A @ F2i
    K3 = F2i @ Mmi @ K_f
    return K1, K2, K3


def error_dynamics_17(K1, K2, K3, F1, F2, A):
    """Coefficients of (17): ``e'' + D1 e' + D0 e = -D_f e_f``; returns ``(D1, D0, Df)``."""
    F2i = np.linalg.inv(F2)
    D1 = F1 - F2 @ A @ F2i + F2 @ K2
    D0 = F2 @ K1 - F2 @ A @ F2i @ F1
    Df = F2 @ K3
    return D1, D0, Df


def sliding_gains(omega_s, zeta_s, phi):
    """Sliding gains from the boundary-layer design: ``beta = omega_s^2``, ``k = 2 zeta_s omega_s phi``.

    Inside the boundary layer the surface obeys ``s'' + (k/phi) s' + beta s = 0``.
    """
    omega_s, zeta_s, phi = (np.asarray(v, dtype=float) for v in (omega_s, zeta_s, phi))
    return 2.0 * zeta_s * omega_s * phi, omega_s**2


def fast_gain_design(H11, H12, K_eff, c, zeta_target):
    """Design rule of §1.9 for the fast law (27), scalar y: ``K_p = max(0, (2 zeta w_f - H11 c)/|H12|^2)``.

    Parameters
    ----------
    H11 : float
    H12 : array (nslow,)
    K_eff : float   base stiffness (plus gravity stiffness) [N/m]
    c : float       base damper [N s/m]
    zeta_target : float
    """
    H11 = float(np.asarray(H11).squeeze())
    h12 = np.asarray(H12, dtype=float).ravel()
    w_f = np.sqrt(K_eff * H11)
    return max(0.0, (2.0 * zeta_target * w_f - H11 * c) / float(h12 @ h12))


def fast_damping_ratios(H11, H12, K_eff, c, k_p) -> np.ndarray:
    """Damping ratios of the fast design model with the fast law (27), ``K_p = k_p I``.

    ``y'' = -H11 K_eff y - (H11 c + k_p H12 H12^T) y'`` (slow variables frozen, §1.5, §1.9),
    one ratio ``-Re(lambda)/|lambda|`` per mode (a real eigenvalue counts as 1), ascending.

    Parameters
    ----------
    H11 : array (ny, ny)
    H12 : array (ny, nslow)
    K_eff : array (ny, ny)   spring plus gravity stiffness [N/m or N m/rad]
    c : array (ny, ny)       base damping [N s/m or N m s/rad]
    k_p : float              fast gain

    Returns
    -------
    ndarray (ny,)
    """
    H11, H12 = np.atleast_2d(H11), np.atleast_2d(H12)
    ny = H11.shape[0]
    D = H11 @ np.atleast_2d(c) + k_p * H12 @ H12.T
    A = np.block([[np.zeros((ny, ny)), np.eye(ny)], [-H11 @ np.atleast_2d(K_eff), -D]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag >= 0]  # one per complex pair (and every real root)
    z = np.where(np.abs(lam.imag) > 1e-12 * np.abs(lam), -lam.real / np.abs(lam), 1.0)
    return np.sort(z)[:ny] if len(z) >= ny else np.sort(z)


def fast_gain_multi(H11, H12, K_eff, c, zeta_target, rel_tol=1e-10, rate_max=np.inf):
    """The fast-law rule for any number of flexible coordinates: ``K_p = k_p I`` in (27).

    The smallest ``k_p >= 0`` for which every mode of the fast design model
    (:func:`fast_damping_ratios`) has a damping ratio of at least ``zeta_target``; if no k_p
    reaches it (a mode the arm cannot move: ``H12`` nearly rank deficient), the k_p that
    maximises the smallest ratio.  For one flexible coordinate it is the closed form of
    :func:`fast_gain_design`.  ``rate_max`` [rad/s] caps the gain: no eigenvalue of the fast
    design model may be faster (an overdamped mode's fast real root is what an explicit
    integrator at a given dt cannot follow).

    Returns
    -------
    k_p : float
    zetas : tuple of float   the damping ratios with it
    """
    H11, H12 = np.atleast_2d(H11), np.atleast_2d(H12)

    ny = H11.shape[0]

    def rate(k):
        D = H11 @ np.atleast_2d(c) + k * H12 @ H12.T
        A = np.block([[np.zeros((ny, ny)), np.eye(ny)], [-H11 @ np.atleast_2d(K_eff), -D]])
        return float(np.max(np.abs(np.linalg.eigvals(A))))

    def worst(k):
        if rate(k) > rate_max:
            return -np.inf  # not allowed: counts as worse than any damping ratio
        return float(np.min(fast_damping_ratios(H11, H12, K_eff, c, k)))

    if worst(0.0) >= zeta_target:
        return 0.0, tuple(fast_damping_ratios(H11, H12, K_eff, c, 0.0))
    # scale: the gain that gives a ratio of 1 to a mode of frequency w through |H12|^2
    w = float(np.sqrt(np.max(np.abs(np.linalg.eigvals(H11 @ np.atleast_2d(K_eff))))))
    k0 = 2.0 * w / max(float(np.max(np.linalg.eigvalsh(H12 @ H12.T))), 1e-300)
    grid = k0 * np.logspace(-6, 3, 91)
    vals = [worst(k) for k in grid]
    hit = next((i for i, v in enumerate(vals) if v >= zeta_target), None)
    if hit is None:
        k = float(grid[int(np.argmax(vals))])
        return k, tuple(fast_damping_ratios(H11, H12, K_eff, c, k))
    lo, hi = (0.0 if hit == 0 else float(grid[hit - 1])), float(grid[hit])
    while hi - lo > rel_tol * hi:  # bisection to the smallest gain meeting the target
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if worst(mid) >= zeta_target else (mid, hi)
    return hi, tuple(fast_damping_ratios(H11, H12, K_eff, c, hi))
