"""Message definitions: .msg parsing, rosbag2 full-definition text, RIHS01 type hashes."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from disk_flutter_ros.bag import msgdef, schemas
from disk_flutter_ros.bag._builtin_msgs import TEXTS
from disk_flutter_ros.bag.errors import SchemaParseError, UnknownSchemaError

SHARE = Path(sys.prefix) / "share"
SEP = "=" * 80
PROJECT_TYPES = ("SpindleSpeed", "ProbeFrame", "FlutterStatus", "SafeSpeed", "Spectrum")


def installed_types() -> list[str]:
    return sorted(f"{p.parent.parent.name}/msg/{p.stem}" for p in SHARE.glob("*/msg/*.msg"))


def share_text(type_name: str) -> str:
    pkg, _, typ = type_name.split("/")
    return (SHARE / pkg / "msg" / f"{typ}.msg").read_text()


def test_installed_message_set_is_what_the_tests_assume():
    types = installed_types()
    assert len(types) > 100
    for t in (
        "std_msgs/msg/Header",
        "diagnostic_msgs/msg/DiagnosticArray",
        "rosgraph_msgs/msg/Clock",
    ):
        assert t in types


def test_probe_frame_definition_is_rosbag2_text_exactly():
    got = schemas.definition("disk_flutter_msgs/msg/ProbeFrame")
    want = (
        (schemas.REPO_MSG_DIR / "ProbeFrame.msg").read_text()
        + f"\n{SEP}\nMSG: std_msgs/Header\n"
        + share_text("std_msgs/msg/Header")
        + f"\n{SEP}\nMSG: builtin_interfaces/Time\n"
        + share_text("builtin_interfaces/msg/Time")
    )
    assert got == want
    # short and full type names give the same text
    assert schemas.definition("disk_flutter_msgs/ProbeFrame") == got


def test_diagnostic_array_definition_order_depth_first_sorted():
    got = schemas.definition("diagnostic_msgs/msg/DiagnosticArray")
    heads = [line for line in got.splitlines() if line.startswith("MSG: ")]
    # rosbag2: dependencies of each type in sorted (std::set) order, depth first, each once
    assert heads == [
        "MSG: diagnostic_msgs/DiagnosticStatus",
        "MSG: diagnostic_msgs/KeyValue",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    assert got.startswith(share_text("diagnostic_msgs/msg/DiagnosticArray") + "\n" + SEP + "\n")
    assert got.count(SEP) == 4
    assert all(len(line) == 80 for line in got.splitlines() if line.startswith("="))


def test_each_dependency_once_for_types_that_reuse_them():
    # nav_msgs/Odometry uses Header, and Pose/Twist (both use Vector3 / Point, Quaternion)
    text = schemas.definition("nav_msgs/msg/Odometry")
    heads = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert len(heads) == len(set(heads))
    assert set(heads) == {
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
        "geometry_msgs/TwistWithCovariance",
        "geometry_msgs/Twist",
        "geometry_msgs/Vector3",
    }
    # and the split recovers every type's own text
    parts = msgdef.split_definition("nav_msgs/msg/Odometry", text)
    for name, body in parts.items():
        assert body.rstrip("\n") == share_text(name).rstrip("\n"), name


@pytest.mark.parametrize("name", PROJECT_TYPES)
def test_project_types_come_from_the_repository(name):
    full = f"disk_flutter_msgs/msg/{name}"
    assert schemas.msg_text(full) == (schemas.REPO_MSG_DIR / f"{name}.msg").read_text()
    spec = schemas.specs(full)[full]
    assert spec.fields[0].name == "header"
    assert spec.fields[0].type.base == "std_msgs/msg/Header"


def test_constants_are_parsed_not_fields():
    spec = schemas.specs("disk_flutter_msgs/msg/FlutterStatus")[
        "disk_flutter_msgs/msg/FlutterStatus"
    ]
    consts = {c.name: c.value for c in spec.constants}
    assert consts["WARN"] == 1 and consts["STATE_LOCKED_IN"] == "LOCKED_IN"
    assert "WARN" not in [f.name for f in spec.fields]
    safe = schemas.specs("disk_flutter_msgs/msg/SafeSpeed")["disk_flutter_msgs/msg/SafeSpeed"]
    assert {c.name: c.value for c in safe.constants} == {"BELOW": -1, "STAY": 0, "ABOVE": 1}


def test_every_installed_type_hash_matches_ros():
    """Parser and RIHS01 hash against the hashes rosidl wrote next to every installed .msg."""
    checked = 0
    for t in installed_types():
        pkg, _, typ = t.split("/")
        info = json.loads((SHARE / pkg / "msg" / f"{typ}.json").read_text())
        want = {h["type_name"]: h["hash_string"] for h in info["type_hashes"]}
        assert schemas.type_hash(t) == want[t], t
        checked += 1
    assert checked == len(installed_types())


def test_mcap_ros2_parses_every_definition():
    from mcap_ros2._dynamic import generate_dynamic

    for t in installed_types():
        decoders = generate_dynamic(t, schemas.definition(t))
        assert t in decoders


def test_fallback_texts_equal_the_installed_files():
    assert len(TEXTS) >= 8
    for t, text in TEXTS.items():
        assert text == share_text(t), t


def test_fallback_used_without_ros_share(monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "prefix", str(tmp_path))  # no share/ there
    schemas._clear_caches()
    try:
        assert schemas.msg_text("std_msgs/msg/Header") == TEXTS["std_msgs/msg/Header"]
        d = schemas.definition("disk_flutter_msgs/msg/SpindleSpeed")
        assert "MSG: builtin_interfaces/Time" in d
        with pytest.raises(UnknownSchemaError) as info:
            schemas.msg_text("geometry_msgs/msg/Point")
        assert "geometry_msgs/msg/Point" in str(info.value)
        assert str(tmp_path) in str(info.value)  # names where it looked
    finally:
        monkeypatch.undo()
        schemas._clear_caches()


def test_add_search_dir(tmp_path):
    (tmp_path / "Thing.msg").write_text("int32 a\nmy_pkg/Other b\n")
    (tmp_path / "Other.msg").write_text("string s\n")
    schemas.add_search_dir("my_pkg", tmp_path)
    try:
        d = schemas.definition("my_pkg/msg/Thing")
        assert d == f"int32 a\nmy_pkg/Other b\n\n{SEP}\nMSG: my_pkg/Other\nstring s\n"
        c = schemas.codec("my_pkg/msg/Thing")
        assert c.decode(c.encode({"a": 3, "b": {"s": "x"}})).b.s == "x"
    finally:
        schemas._extra_dirs.pop("my_pkg")
        schemas._clear_caches()


def test_unknown_type_is_a_clear_error():
    with pytest.raises(UnknownSchemaError) as info:
        schemas.definition("disk_flutter_msgs/msg/NoSuchThing")
    assert "disk_flutter_msgs/msg/NoSuchThing" in str(info.value)
    assert isinstance(info.value, LookupError)
    with pytest.raises(SchemaParseError):
        msgdef.full_name("not a type")


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("int32 a\nfloat64 b c d\n", None),
        ("int32 a\nfloat65x! b\n", "line 2"),
        ("int32 a\n\nint32 2bad\n", "line 3"),
        ("int32[<=] a\n", "line 1"),
        ("std_msgs/Header X=1\n", "line 1"),
        ("float64 a nope\n", "line 1"),
    ],
)
def test_parse_errors_name_type_and_line(text, where):
    if where is None:  # "float64 b c d": a default value "c d" that is not a number
        where = "line 2"
    with pytest.raises(SchemaParseError) as info:
        msgdef.parse_msg("pkg/msg/T", text)
    assert "pkg/msg/T" in str(info.value) and where in str(info.value)


def test_parse_field_kinds():
    spec = msgdef.parse_msg(
        "pkg/T",
        "# comment\nint8[3] fixed\nfloat64[] seq\nuint16[<=4] bounded\nstring<=5 name\n"
        'string greeting "hi # not a comment"  # a comment\nOther o\nbool flag true\n'
        "int32 K = 7\n",
    )
    f = {x.name: x for x in spec.fields}
    assert f["fixed"].type == msgdef.FieldType("int8", 3)
    assert f["seq"].type == msgdef.FieldType("float64", -1)
    assert f["bounded"].type == msgdef.FieldType("uint16", -1, 4)
    assert f["name"].type == msgdef.FieldType("string", None, None, 5)
    assert f["greeting"].default == "hi # not a comment"
    assert f["o"].type.base == "pkg/msg/Other"
    assert f["flag"].default is True
    assert spec.constants == (msgdef.Constant("K", "int32", 7),)
    assert spec.dependencies() == ["pkg/msg/Other"]


def test_split_definition_rejects_idl_and_missing_headers():
    with pytest.raises(SchemaParseError, match="IDL"):
        msgdef.split_definition("a/msg/B", f"int32 x\n{SEP}\nIDL: a/msg/C\nmodule a {{}};\n")
    with pytest.raises(SchemaParseError, match="MSG:"):
        msgdef.split_definition("a/msg/B", f"int32 x\n{SEP}\nint32 y\n")


def test_bag_package_needs_no_rclpy():
    """Bags are read and written on a laptop without ROS: disk_flutter_ros.bag must not
    import rclpy (nor the ros/ adapter)."""
    import subprocess

    code = (
        "import sys, disk_flutter_ros.bag as b\n"
        "from disk_flutter_ros.bag import reader, writer, schemas, cdr, qos\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')"
        " or m.startswith('disk_flutter_ros.ros')]\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
