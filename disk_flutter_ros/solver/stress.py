"""In-plane (membrane) stresses of the annulus: plane-stress Lame solutions.

Both are axisymmetric; positive is tension.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def centrifugal_stress(
    r: npt.ArrayLike, a: float, b: float, nu: float, rho: float, omega: float
) -> tuple[FloatArray, FloatArray]:
    """sigma_r, sigma_theta (Pa) of an annulus spinning at ``omega`` (rad/s), free edges.

    sigma_r = (3+nu)/8 rho Omega^2 (a^2 + b^2 - a^2 b^2 / r^2 - r^2),
    sigma_t = (3+nu)/8 rho Omega^2 (a^2 + b^2 + a^2 b^2 / r^2 - (1+3 nu)/(3+nu) r^2).
    """
    r = np.asarray(r, dtype=float)
    c = (3.0 + nu) / 8.0 * rho * omega**2
    sr = c * (a * a + b * b - a * a * b * b / r**2 - r**2)
    st = c * (a * a + b * b + a * a * b * b / r**2 - (1.0 + 3.0 * nu) / (3.0 + nu) * r**2)
    return sr, st


def edge_load_stress(
    r: npt.ArrayLike, a: float, b: float, inner_pa: float, outer_pa: float
) -> tuple[FloatArray, FloatArray]:
    """sigma_r, sigma_theta (Pa) from uniform radial tractions at r = a and r = b.

    sigma_r = A - B / r^2, sigma_t = A + B / r^2, with sigma_r(a) = inner_pa and
    sigma_r(b) = outer_pa.
    """
    r = np.asarray(r, dtype=float)
    B = (outer_pa - inner_pa) / (1.0 / a**2 - 1.0 / b**2)
    A = outer_pa + B / b**2
    return A - B / r**2, A + B / r**2
