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
