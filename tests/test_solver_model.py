"""Disk model validation, disk files, overrides and the FlutterMap artefact."""

from __future__ import annotations

import json
import math

import pytest

from disk_flutter_ros.errors import ConfigError, DiskFileError, MapError
from disk_flutter_ros.solver.diskfile import (
    Overrides,
    default_disk_data,
    load_disk,
    parse_guide,
)
from disk_flutter_ros.solver.flutter_map import FlutterMap
from disk_flutter_ros.solver.model import DiskModel


def with_value(path: str, value):
    data = default_disk_data()
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    if value is KeyError:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


BAD = [
    ("geometry.inner_radius_m", 0.0, "geometry.inner_radius_m"),
    ("geometry.inner_radius_m", -0.1, "geometry.inner_radius_m"),
    ("geometry.outer_radius_m", 0.05, "geometry.outer_radius_m"),
    ("geometry.thickness_m", 0.0, "geometry.thickness_m"),
    ("geometry.thickness_m", 0.05, "geometry.thickness_m"),
    ("geometry.thickness_m", "thin", "geometry.thickness_m"),
    ("geometry.thickness_m", math.nan, "geometry.thickness_m"),
    ("geometry.thickness_m", KeyError, "geometry.thickness_m"),
    ("material.youngs_modulus_pa", -1.0, "material.youngs_modulus_pa"),
    ("material.poisson_ratio", 0.5, "material.poisson_ratio"),
    ("material.density_kg_m3", 0.0, "material.density_kg_m3"),
    ("material.density_kg_m3", True, "material.density_kg_m3"),
    ("guides.0.radius_m", 0.5, "guides[0].radius_m"),
    ("guides.0.radius_m", 0.01, "guides[0].radius_m"),
    ("guides.1.stiffness_n_m", -5.0, "guides[1].stiffness_n_m"),
    ("guides.2.damping_n_s_m", -1.0, "guides[2].damping_n_s_m"),
    ("guides.3.angular_span_deg", 400.0, "guides[3].angular_span_deg"),
    ("guides.0.angle_deg", KeyError, "guides[0].angle_deg"),
    ("guides.0.colour", "red", "guides[0].colour"),
    ("damping.modal_damping_ratio", 1.5, "damping.modal_damping_ratio"),
    ("discretisation.nodal_diameters", 0, "discretisation.nodal_diameters"),
    ("discretisation.nodal_diameters", 2.5, "discretisation.nodal_diameters"),
    ("discretisation.nodal_circles", -1, "discretisation.nodal_circles"),
    ("discretisation.radial_basis_size", 4, "discretisation.radial_basis_size"),
    ("speed.max_speed_rpm", 0.0, "speed.max_speed_rpm"),
    ("speed.max_speed_rpm", KeyError, "speed.max_speed_rpm"),
    ("edge_loads.outer_traction_pa", math.inf, "edge_loads.outer_traction_pa"),
    ("geometry", KeyError, "geometry"),
    ("material", 3, "material"),
    ("bogus", {}, "bogus"),
]


@pytest.mark.parametrize(("path", "value", "field"), BAD)
def test_every_bad_field_is_named_with_its_value(path, value, field):
    with pytest.raises(ConfigError) as info:
        DiskModel.from_dict(with_value(path, value))
    assert info.value.field == field
    assert field in str(info.value)
    if value is not KeyError and not isinstance(value, dict):
        assert repr(value) in str(info.value)


def test_default_disk_is_realistic_and_holds_every_rigid_motion(default_model):
    g = default_model.geometry
    assert 0.5 <= 2 * g.outer_radius_m <= 0.6
    assert 1.5e-3 <= g.thickness_m <= 2e-3
    assert all(gd.radius_m > 0.7 * g.outer_radius_m for gd in default_model.guides)


def test_model_dict_round_trip(default_model):
    again = DiskModel.from_dict(json.loads(json.dumps(default_model.to_dict())))
    assert again == default_model


def test_disk_file_errors_name_the_file(tmp_path):
    with pytest.raises(DiskFileError, match="cannot read"):
        load_disk(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\n")
    with pytest.raises(DiskFileError, match=r"bad\.toml"):
        load_disk(bad)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[geometry]\ninner_radius_m = 0.1\nouter_radius_m = 0.05\n")
    with pytest.raises(ConfigError, match=r"wrong\.toml"):
        load_disk(wrong)


def test_overrides_replace_values_and_guides():
    data = Overrides(thickness_m=0.002, guides=((0.25, 45.0, 1e5),)).apply(default_disk_data())
    model = DiskModel.from_dict(data)
    assert model.geometry.thickness_m == 0.002
    assert len(model.guides) == 1 and model.guides[0].angle_deg == 45.0
    assert DiskModel.from_dict(Overrides(no_guides=True).apply(default_disk_data())).guides == ()
    with pytest.raises(ConfigError, match="--guide"):
        parse_guide("0.25,45")
    with pytest.raises(ConfigError, match="--guide"):
        parse_guide("a,b,c")


def test_flutter_map_round_trips_through_json(default_map, tmp_path):
    path = tmp_path / "map.json"
    default_map.save(path)
    again = FlutterMap.load(path)
    assert again.zones == default_map.zones
    assert again.critical_speeds == default_map.critical_speeds
    assert again.model == default_map.model
    assert [b.label for b in again.branches] == [b.label for b in default_map.branches]
    lines = again.predicted_lines(2000.0)
    assert lines == default_map.predicted_lines(2000.0)


def test_flutter_map_refuses_bad_files(default_map, tmp_path):
    with pytest.raises(MapError, match="cannot read"):
        FlutterMap.load(tmp_path / "none.json")
    p = tmp_path / "corrupt.json"
    p.write_text("{not json")
    with pytest.raises(MapError, match="not valid JSON"):
        FlutterMap.load(p)
    d = default_map.to_dict()
    d["schema_version"] = 99
    with pytest.raises(MapError, match="schema_version"):
        FlutterMap.from_dict(d)
    # a map of the same keys from before the guide pads' static correction: recompute it
    d["schema_version"] = 1
    with pytest.raises(MapError, match=r"schema_version = 1, .*recompute the map"):
        FlutterMap.from_dict(d)
    d = default_map.to_dict()
    d["disk"]["geometry"]["thickness_m"] = 0.0018  # another disk than the map was made for
    with pytest.raises(MapError, match="model_sha256"):
        FlutterMap.from_dict(d)
    d = default_map.to_dict()
    del d["flutter_zones"]
    with pytest.raises(MapError, match="malformed"):
        FlutterMap.from_dict(d)


def test_map_queries(default_map):
    z = default_map.flutter_zones[0]
    mid = 0.5 * (z.start_rpm + z.end_rpm)
    assert default_map.zone_at(mid) is not None
    assert default_map.zone_at(z.start_rpm - 1.0) != z
    zone, dist = default_map.nearest_zone(z.start_rpm - 50.0)
    assert zone == z and dist == pytest.approx(50.0)
    _, d = default_map.nearest_critical(default_map.critical_speeds[0].rpm + 3.0)
    assert d == pytest.approx(3.0, abs=1e-6)
    windows = default_map.safe_windows(margin_rpm=30.0, min_rpm=500.0, max_rpm=2900.0)
    for w in windows:
        assert w.start_rpm >= 500.0 and w.end_rpm <= 2900.0
        for zz in default_map.zones:
            assert (
                w.end_rpm <= zz.start_rpm - 30.0 + 1e-9 or w.start_rpm >= zz.end_rpm + 30.0 - 1e-9
            )
    assert windows[0].start_rpm == 500.0
    with pytest.raises(MapError, match="margin_rpm"):
        default_map.safe_windows(margin_rpm=-1.0)
    lines = default_map.predicted_lines(1000.0)
    assert len(lines) > 20 and all(line.freq_hz >= 0 for line in lines)
    assert lines == sorted(lines, key=lambda line: line.freq_hz)
