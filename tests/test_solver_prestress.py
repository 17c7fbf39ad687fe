"""Thermal and roll-tensioning eigenstrain stresses (solver/prestress.py) and their effect
on the disk, against independent references:

- the stresses against a numerical solution of the plane-stress displacement equation
  (scipy's solve_bvp, free edges), plus equilibrium, compatibility and the free-edge
  conditions checked by finite differences, and "a uniform eigenstrain gives no stress";
- the first-order frequency shift of a free-free annulus against the energy (Rayleigh)
  quotient over its exact Bessel-function mode shape;
- the rigid translation and tilt get no stiffness from a self-equilibrated field;
- the known trends: a hot rim lowers the low-n critical speeds, a hot centre raises them,
  a tension band near 0.7 b raises the n >= 3 critical speeds.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import integrate, special

from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.solver.critical import critical_speeds
from disk_flutter_ros.solver.diskfile import load_disk
from disk_flutter_ros.solver.eigen import rad_s_from_rpm
from disk_flutter_ros.solver.model import DiskModel
from disk_flutter_ros.solver.prestress import (
    TensioningBand,
    Thermal,
    eigenstrain,
    eigenstrain_stress,
    hot_rim,
)
from disk_flutter_ros.solver.system import assemble

from reference_plates import annular_free_free_lambda2

A, B = 0.075, 0.28
E, NU = 2.1e11, 0.3
PROFILE = Thermal((0.075, 0.2, 0.28), (0.0, 3.0, 20.0))
BAND = TensioningBand(0.2, 0.03, 3e-4)


def _bvp_stress(thermal: Thermal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sigma_r, sigma_theta from u'' + u'/r - u/r^2 = (1 + nu) e*'(r), sigma_r(a) = sigma_r(b)
    = 0 (plane stress), solved numerically: an independent route to the same stresses."""
    r = np.unique(np.concatenate([np.linspace(A, B, 2001), thermal.radii_m]))
    alpha = thermal.expansion_coefficient_1_k

    def e_star(x: np.ndarray) -> np.ndarray:
        return alpha * np.interp(x, thermal.radii_m, thermal.temperature_rise_k)

    def de_star(x: np.ndarray) -> np.ndarray:
        h = 1e-7
        return (e_star(x + h) - e_star(x - h)) / (2 * h)

    def rhs(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        u, du = y
        return np.vstack([du, -du / x + u / x**2 + (1 + NU) * de_star(x)])

    def sigma_r(x: float, u: float, du: float) -> float:
        return E / (1 - NU**2) * (du + NU * u / x - (1 + NU) * e_star(np.array([x]))[0])

    def bc(ya: np.ndarray, yb: np.ndarray) -> np.ndarray:
        return np.array([sigma_r(A, *ya), sigma_r(B, *yb)])

    sol = integrate.solve_bvp(rhs, bc, r, np.zeros((2, r.size)), tol=1e-8, max_nodes=10**6)
    assert sol.success, sol.message
    u, du = sol.sol(r)
    e = e_star(r)
    sr = E / (1 - NU**2) * (du + NU * u / r - (1 + NU) * e)
    st = E / (1 - NU**2) * (u / r + NU * du - (1 + NU) * e)
    return r, sr, st


def test_stresses_match_the_displacement_equation() -> None:
    r, sr_ref, st_ref = _bvp_stress(PROFILE)
    sr, st = eigenstrain_stress(r, A, B, E, PROFILE)
    scale = np.max(np.abs(st_ref))
    assert scale > 1e6  # 20 K at the rim: tens of MPa
    np.testing.assert_allclose(sr, sr_ref, atol=1e-4 * scale)
    np.testing.assert_allclose(st, st_ref, atol=1e-4 * scale)


def test_free_edges_equilibrium_compatibility_with_bands() -> None:
    r = np.linspace(A, B, 40001)
    sr, st = eigenstrain_stress(r, A, B, E, PROFILE, (BAND,))
    assert abs(sr[0]) < 1e-6 and abs(sr[-1]) < 1e-6
    knots = np.array([0.185, 0.2, 0.215])
    far = np.min(np.abs(r[:, None] - knots), axis=1) > 2e-5
    far[:2] = far[-2:] = False
    scale = np.max(np.abs(st))
    equilibrium = np.gradient(r * sr, r) - st  # d(r sigma_r)/dr = sigma_theta
    assert np.max(np.abs(equilibrium[far])) < 1e-6 * scale
    e = eigenstrain(r, A, B, PROFILE, (BAND,))
    eps_r = (sr - NU * st) / E + e
    eps_t = (st - NU * sr) / E + e
    compatibility = np.gradient(r * eps_t, r) - eps_r  # d(r eps_theta)/dr = eps_r
    assert np.max(np.abs(compatibility[far])) < 1e-6 * np.max(np.abs(e))
    # self-equilibrated: no net hoop force, no net radial load at the edges
    assert abs(integrate.trapezoid(st, r)) < 1e-4 * scale * (B - A)


def test_uniform_eigenstrain_gives_no_stress() -> None:
    r = np.linspace(A, B, 50)
    for field in (Thermal((0.1,), (7.0,)), None):
        band = () if field is not None else (TensioningBand(0.1775, 0.21, 2e-4),)
        sr, st = eigenstrain_stress(r, A, B, E, field, band)
        assert np.max(np.abs(sr)) < 1e-3 and np.max(np.abs(st)) < 1e-3


def _bessel_mode(n: int, lam: float) -> tuple:
    """The exact free-free mode W(r) (and W') of the annulus at lambda = k b, from the
    null vector of the edge conditions built here with unscaled Bessel functions."""
    k = lam / B

    def funcs(x: float, d: int) -> np.ndarray:
        return (
            np.array(
                [
                    special.jvp(n, x, d),
                    special.yvp(n, x, d),
                    special.ivp(n, x, d),
                    special.kvp(n, x, d),
                ]
            )
            * k**d
        )

    def rows(r: float) -> list[np.ndarray]:
        W, W1, W2, W3 = (funcs(k * r, d) for d in range(4))
        m = W2 + NU * (W1 / r - n * n * W / r**2)
        v = W3 + W2 / r - (1 + (2 - NU) * n * n) * W1 / r**2 + (3 - NU) * n * n * W / r**3
        return [m, v]

    M = np.array(rows(A) + rows(B))
    c = np.linalg.svd(M)[2][-1]
    return (lambda r: funcs(k * r, 0) @ c), (lambda r: funcs(k * r, 1) @ c)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_first_order_frequency_shift_equals_the_energy_quotient(n: int) -> None:
    base = load_disk()
    model = dataclasses.replace(base, guides=())
    g, m = model.geometry, model.material
    assert (g.inner_radius_m, g.outer_radius_m) == (A, B)
    small = hot_rim(A, B, 0.05)  # small enough for first order (0.05 K)
    hot = dataclasses.replace(model, thermal=small)
    lam2 = annular_free_free_lambda2(n, A / B, m.poisson_ratio, 1)[0]
    W, W1 = _bessel_mode(n, float(np.sqrt(lam2)))
    h = g.thickness_m

    def sig(r: float) -> tuple[float, float]:
        sr, st = eigenstrain_stress(np.array([r]), A, B, m.youngs_modulus_pa, small)
        return float(sr[0]), float(st[0])

    num = integrate.quad(
        lambda r: h * (sig(r)[0] * W1(r) ** 2 + sig(r)[1] * n * n * W(r) ** 2 / r**2) * r,
        A,
        B,
        points=list(small.radii_m[1:-1]),
        limit=200,
    )[0]
    den = integrate.quad(lambda r: m.density_kg_m3 * h * W(r) ** 2 * r, A, B, limit=200)[0]
    shift_ref = num / den

    def omega2(mod: DiskModel) -> float:
        s = assemble(mod)
        sel = (s.dofs.n == n) & (s.dofs.kind == 0)
        K = s.conservative_stiffness(0.0, guided=False)[np.ix_(sel, sel)]
        return float(np.linalg.eigvalsh(K)[0])

    shift = omega2(hot) - omega2(model)
    assert shift_ref < 0  # a hot rim softens the low modes
    assert shift == pytest.approx(shift_ref, rel=0.01)


def test_rigid_motions_get_no_stiffness_from_a_self_equilibrated_field() -> None:
    model = dataclasses.replace(load_disk(), thermal=PROFILE, tensioning=(BAND,))
    s = assemble(model)
    rigid = np.flatnonzero((s.dofs.s == 0) & (s.dofs.n <= 1))
    assert rigid.size == 3
    scale = np.max(np.abs(np.diag(s.k_prestress)))
    assert scale > 0
    assert np.max(np.abs(s.k_prestress[np.ix_(rigid, rigid)])) < 1e-9 * scale


def _unguided_critical(model: DiskModel) -> dict[int, float]:
    out: dict[int, float] = {}
    for c in critical_speeds(assemble(model), rad_s_from_rpm(6000.0), guided=False):
        out.setdefault(c.n, c.rpm)
    return out


def test_trends_hot_rim_hot_centre_tension_band() -> None:
    base = load_disk()
    nominal = _unguided_critical(base)
    rim = _unguided_critical(dataclasses.replace(base, thermal=hot_rim(A, B, 3.0)))
    centre = _unguided_critical(dataclasses.replace(base, thermal=Thermal((A, B), (3.0, 0.0))))
    band = _unguided_critical(
        dataclasses.replace(base, tensioning=(TensioningBand(0.7 * B, 0.02, 3e-4),))
    )
    for n in (2, 3, 4):
        assert rim[n] < nominal[n] < centre[n], n
    for n in (3, 4, 5):
        assert band[n] > nominal[n], n
    # the figure: +3 K quadratic rim with E 2 % low moves (2,0) from about 1410 rpm
    # to about 1113 rpm
    e_low = dataclasses.replace(
        base.material, youngs_modulus_pa=0.98 * base.material.youngs_modulus_pa
    )
    both = _unguided_critical(dataclasses.replace(base, thermal=hot_rim(A, B, 3.0), material=e_low))
    assert nominal[2] == pytest.approx(1410, abs=5)
    assert both[2] == pytest.approx(1113, abs=10)


def test_disk_file_sections_round_trip_and_errors() -> None:
    data = load_disk().to_dict()
    assert "thermal" not in data and "tensioning" not in data  # nominal dict unchanged
    data["thermal"] = {"radii_m": [0.075, 0.2, 0.28], "temperature_rise_k": [0.0, 3.0, 20.0]}
    data["tensioning"] = [{"radius_m": 0.2, "width_m": 0.03, "eigenstrain": 3e-4}]
    model = DiskModel.from_dict(data)
    assert model.thermal is not None and model.thermal.expansion_coefficient_1_k == 1.2e-5
    assert DiskModel.from_dict(model.to_dict()) == model
    bad = [
        ("thermal", {"radii_m": [0.2, 0.1], "temperature_rise_k": [1, 2]}, "thermal.radii_m"),
        ("thermal", {"radii_m": [0.2], "temperature_rise_k": [1, 2]}, "temperature_rise_k"),
        ("thermal", {"radii_m": [0.01], "temperature_rise_k": [1]}, "thermal.radii_m"),
        ("thermal", {"radii_m": [0.2], "temperature_rise_k": [1], "x": 1}, "thermal.x"),
        ("thermal", {"radii_m": [0.2]}, "thermal.temperature_rise_k"),
        ("thermal", {"radii_m": [0.2], "temperature_rise_k": [float("nan")]}, "rise_k[0]"),
        ("tensioning", [{"radius_m": 0.2, "width_m": -1, "eigenstrain": 1e-4}], "width_m"),
        ("tensioning", [{"radius_m": 0.2, "width_m": 0.03}], "tensioning[0].eigenstrain"),
        ("tensioning", [{"radius_m": 0.279, "width_m": 0.03, "eigenstrain": 1e-4}], "radius"),
        ("tensioning", {"radius_m": 0.2}, "tensioning"),
    ]
    for key, value, field_name in bad:
        d = load_disk().to_dict()
        d[key] = value
        with pytest.raises(ConfigError, match=field_name.replace("[", r"\[").replace("]", r"\]")):
            DiskModel.from_dict(d)


def test_a_disk_buckled_at_rest_is_reported_as_such() -> None:
    """+15 K at the rim (quadratic) buckles the default disk's (2,0) mode at rest: its
    unguided (2,0) stiffness turns negative (checked directly on the plate block), and the
    map says the disk cannot run instead of offering a zone list as a map of speeds."""
    from disk_flutter_ros.solver.analysis import compute_map

    base = load_disk()
    hot = dataclasses.replace(base, thermal=hot_rim(A, B, 15.0))
    s = assemble(hot)
    sel = (s.dofs.n == 2) & (s.dofs.kind == 0)
    assert np.linalg.eigvalsh(s.conservative_stiffness(0.0, guided=False)[np.ix_(sel, sel)])[0] < 0
    fmap = compute_map(hot, max_rpm=600.0)
    assert fmap.warnings[0].startswith("statically unstable at rest")
    assert "(2,0)" in fmap.warnings[0]
    assert not any("statically" in w for w in compute_map(base, max_rpm=600.0).warnings)
