"""The flutter map in words: the text ``disk-flutter map`` and the demo print."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .flutter_map import FlutterMap


def interlacing_line(fmap: FlutterMap) -> str:
    """The interlacing check (2018) in words; on a disk with a free rigid motion (critical
    at every speed) it says why the bound tells nothing there."""
    i = fmap.interlacing
    first = "none in range" if i.first_critical_rpm is None else f"{i.first_critical_rpm:.1f} rpm"
    bound = "beyond range" if i.bound_rpm is None else f"{i.bound_rpm:.1f} rpm"
    line = (
        f"Interlacing (2018): first critical {first} <= bound {bound} "
        f"({i.constraints} point constraints): {'holds' if i.holds else 'VIOLATED'}"
    )
    free = i.first_critical_rpm is not None and i.first_critical_rpm < 0.5
    if free:
        line += (
            " -- not informative here: the disk keeps a free rigid-body motion (axial "
            "translation or tilt, zero stiffness), which is critical at every speed, so the "
            "first critical speed and the bound are both 0 rpm; add or move guides to hold it"
        )
    return line


def map_summary(fmap: FlutterMap, compute_time_s: float) -> str:
    """The disk, its guided critical speeds, its instability zones, the interlacing check
    and the map's warnings, one line each (``compute_time_s``: how long the map took, s)."""
    m = fmap.model
    g = m.geometry
    lines = [
        m.name,
        f"  {2 * g.outer_radius_m * 1e3:.0f} mm x {g.thickness_m * 1e3:.2f} mm, spline radius "
        f"{g.inner_radius_m * 1e3:.0f} mm, {len(m.guides)} guide pads; map 0-{fmap.max_rpm:g} "
        f"rpm in {compute_time_s:.2f} s ({fmap.eigen_solves} eigen solves)",
        "Critical speeds (guided):",
    ]
    lines += [f"  ({c.n},{c.s})  {c.rpm:8.1f} rpm" for c in fmap.critical_speeds]
    if not fmap.critical_speeds:
        lines.append("  none in range")
    lines.append("Instability zones:")
    for z in fmap.zones:
        end = f"{z.end_rpm:8.1f}" + (" (range end)" if z.open_end else "")
        lines.append(
            f"  {z.kind:10s} {z.start_rpm:8.1f} - {end} rpm  {' + '.join(z.modes):18s} "
            f"{z.frequency_hz:7.2f} Hz  max growth {z.max_growth_rate_1_s:.3g} 1/s"
        )
    if not fmap.zones:
        lines.append("  none in range")
    lines.append(interlacing_line(fmap))
    lines += [f"warning: {w}" for w in fmap.warnings]
    return "\n".join(lines) + "\n"
