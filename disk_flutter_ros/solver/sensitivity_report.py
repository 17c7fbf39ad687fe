"""The sensitivity report of one disk at one speed (``disk-flutter sensitivity --json``).

Plain data, SI inside, rpm and Hz at the edges, the unit of each derivative in its key:
``d_freq_hz_per_k`` is Hz per kelvin of rim temperature rise, ``d_start_rpm_per_pa`` rpm
per pascal, ``..._per_strain`` per unit of tensioning eigenstrain, ``..._per_m`` per metre
of thickness. See :mod:`.parameter_sensitivity` for the physics.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..threads import blas_limited
from .calibration import parameter_value
from .eigen import ModeSet, mode_set, rad_s_from_rpm
from .flutter_map import FlutterMap
from .parameter_sensitivity import (
    UNIT,
    available_parameters,
    critical_speed_sensitivity,
    eigen_sensitivity,
    parameter_derivative,
    zone_edge_sensitivity,
)
from .sensitivity import edge_load_power
from .system import DiskSystem, assemble


def _value(model: Any, name: str) -> float:
    if name == "inner_traction_pa":
        return float(model.edge_loads.inner_traction_pa)
    if name == "outer_traction_pa":
        return float(model.edge_loads.outer_traction_pa)
    return float(parameter_value(model, name))


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@blas_limited
def sensitivity_report(
    fmap: FlutterMap,
    speed_rpm: float,
    labels: Callable[[ModeSet, DiskSystem], list[str]] | None = None,
) -> dict[str, Any]:
    """Sensitivities of the eigenvalues at ``speed_rpm`` and of the map's critical speeds and
    flutter-zone edges to every parameter the disk has, with the edge loads' rate of work.

    Returns
    -------
    dict
        (``labels``: the eigenvalues' labels, default ModeSet.labels.) ``speed_rpm``;
        ``parameters`` ({name: {value, unit}}); ``eigenvalues`` (list of
        {label, n, s, wave, freq_hz, growth_rate_1_s, edge_load_power_w, per_parameter:
        {name: {d_freq_hz_per_<unit>, d_growth_rate_1_s_per_<unit>}}}); ``critical_speeds``
        (list of {n, s, rpm, per_parameter: {name: {d_rpm_per_<unit>}}});
        ``flutter_zones`` (list of {start_rpm, end_rpm, modes, frequency_hz,
        per_parameter: {name: {d_start_rpm_per_<unit>, d_end_rpm_per_<unit>}}}, None for
        an open edge); ``disk``; ``warnings``.
    """
    model = fmap.model
    system = assemble(model)
    names = available_parameters(system)
    derivs = [parameter_derivative(system, n) for n in names]
    omega = rad_s_from_rpm(speed_rpm)
    ms = mode_set(system, omega)
    sens = eigen_sensitivity(system, omega, derivs)
    eigen = []
    for j, lab in enumerate(ms.labels() if labels is None else labels(ms, system)):
        if ms.zero_mode[j]:
            continue
        lam = complex(ms.eigenvalues[j])
        k = int(np.argmin(np.abs(sens.eigenvalues - lam)))
        per = {}
        for name in names:
            d = complex(sens.d_parameter[name][k])
            u = UNIT[name]
            per[name] = {
                f"d_freq_hz_per_{u}": d.imag / (2 * math.pi),
                f"d_growth_rate_1_s_per_{u}": d.real,
            }
        eigen.append(
            {
                "label": lab,
                "n": int(ms.n[j]),
                "s": int(ms.s[j]),
                "wave": ms.wave[j].value,
                "freq_hz": lam.imag / (2 * math.pi),
                "growth_rate_1_s": lam.real,
                "edge_load_power_w": edge_load_power(system, lam, ms.vectors[:, j]),
                "per_parameter": per,
            }
        )
    crit = critical_speed_sensitivity(
        system, rad_s_from_rpm(fmap.max_rpm), derivs, fmap.critical_speeds
    )
    critical = [
        {
            **c.critical.to_dict(),
            "per_parameter": {n: {f"d_rpm_per_{UNIT[n]}": c.d_rpm[n]} for n in names},
        }
        for c in crit
    ]
    zones = []
    warnings = list(fmap.warnings[:1]) if fmap.warnings and "statically" in fmap.warnings[0] else []
    for z in fmap.flutter_zones:
        start, end = zone_edge_sensitivity(system, z, derivs)
        zper: dict[str, dict[str, float | None]] = {}
        for n in names:
            u = UNIT[n]
            zper[n] = {
                f"d_start_rpm_per_{u}": None if start is None else _num(start.d_rpm[n]),
                f"d_end_rpm_per_{u}": None if end is None else _num(end.d_rpm[n]),
            }
        for edge, e in (("start", start), ("end", end)):
            ref = z.start_rpm if edge == "start" else z.end_rpm
            if e is not None and abs(e.rpm - ref) > 1.0:
                warnings.append(
                    f"zone {z.start_rpm:.1f}-{z.end_rpm:.1f} rpm: its {edge} edge moved to "
                    f"{e.rpm:.1f} rpm when put on sigma = 0: its sensitivity may be of "
                    "another eigenvalue"
                )
        zones.append(
            {
                "start_rpm": z.start_rpm,
                "end_rpm": z.end_rpm,
                "modes": list(z.modes),
                "frequency_hz": z.frequency_hz,
                "open_start": z.open_start,
                "open_end": z.open_end,
                "per_parameter": zper,
            }
        )
    if not model.tensioning:
        warnings.append("no [[tensioning]] bands: tensioning_eigenstrain has no sensitivity")
    return {
        "speed_rpm": float(speed_rpm),
        "parameters": {n: {"value": _value(model, n), "unit": UNIT[n]} for n in names},
        "eigenvalues": eigen,
        "critical_speeds": critical,
        "flutter_zones": zones,
        "disk": model.to_dict(),
        "warnings": warnings,
    }
