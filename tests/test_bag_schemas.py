"""Message definitions: .msg parsing (rosbags behind our bounds), rosbag2 full-definition
text, RIHS01 type hashes."""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

import pytest
from rosbags.interfaces import Nodetype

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
    # every block is the type's own text, and the parse holds exactly these types
    blocks = re.split(f"^{SEP}\n", text, flags=re.MULTILINE)
    assert blocks[0].rstrip("\n") == share_text("nav_msgs/msg/Odometry").rstrip("\n")
    for head, block in zip(heads, blocks[1:], strict=True):
        name = msgdef.full_name(head)
        assert block.rstrip("\n") == (f"MSG: {head}\n" + share_text(name)).rstrip("\n"), head
    assert set(schemas.parsed("nav_msgs/msg/Odometry").types) == {
        "nav_msgs/msg/Odometry",
        *(msgdef.full_name(h) for h in heads),
    }


@pytest.mark.parametrize("name", PROJECT_TYPES)
def test_project_types_come_from_the_repository(name):
    full = f"disk_flutter_msgs/msg/{name}"
    assert schemas.msg_text(full) == (schemas.REPO_MSG_DIR / f"{name}.msg").read_text()
    first = schemas.parsed(full).types[full][1][0]
    assert first == ("header", (Nodetype.NAME, "std_msgs/msg/Header"))


def test_constants_are_parsed_not_fields():
    name = "disk_flutter_msgs/msg/FlutterStatus"
    consts, fields = schemas.parsed(name).types[name]
    values = {c[0]: c[2] for c in consts}
    assert values["WARN"] == 1 and values["STATE_LOCKED_IN"] == "LOCKED_IN"
    assert "WARN" not in [f[0] for f in fields]
    name = "disk_flutter_msgs/msg/SafeSpeed"
    safe = schemas.parsed(name).types[name][0]
    assert {c[0]: c[2] for c in safe} == {"BELOW": -1, "STAY": 0, "ABOVE": 1}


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
        ("int32 a\nfloat65x! b\n", "line 2"),
        ("int32 a\n\nint32 2bad\n", "line 3"),
        ("int32[<=] a\n", "line 1"),
        ("std_msgs/Header X=1\n", "line 1"),
        (f"int32 x\n{SEP}\nint32 y\n", "line 2"),  # a block without 'MSG: pkg/Type'
    ],
)
def test_parse_errors_name_type_and_line(text, where):
    with pytest.raises(SchemaParseError) as info:
        msgdef.parse_definition("pkg/msg/T", text)
    assert "pkg/msg/T" in str(info.value) and where in str(info.value)


def test_parse_error_quotes_the_line_not_the_whole_text():
    text = "int32 a\n" * 50_000 + "int32 2bad\n"
    with pytest.raises(SchemaParseError) as info:
        msgdef.parse_definition("pkg/msg/T", text)
    assert "line 50001" in str(info.value) and "'int32 2bad'" in str(info.value)
    assert len(str(info.value)) < 300


def test_parse_field_kinds():
    d = msgdef.parse_definition(
        "pkg/T",
        "# comment\nint8[3] fixed\nfloat64[] seq\nuint16[<=4] bounded\nstring<=5 name\n"
        'string greeting "hi # not a comment"  # a comment\nOther o\nbool flag true\n'
        f"int32 K = 7\n{SEP}\nMSG: pkg/Other\nint32 x\n",
    )
    assert list(d.types) == ["pkg/msg/T", "pkg/msg/Other"]
    consts, fields = d.types["pkg/msg/T"]
    f = dict(fields)
    assert f["fixed"] == (Nodetype.ARRAY, ((Nodetype.BASE, ("int8", 0)), 3))
    assert f["seq"] == (Nodetype.SEQUENCE, ((Nodetype.BASE, ("float64", 0)), 0))
    assert f["bounded"] == (Nodetype.SEQUENCE, ((Nodetype.BASE, ("uint16", 0)), 4))
    assert f["name"] == (Nodetype.BASE, ("string", 5))
    assert f["o"] == (Nodetype.NAME, "pkg/msg/Other")
    assert d.defaults["pkg/msg/T"] == {"greeting": "hi # not a comment", "flag": True}
    assert consts == [("K", "int32", 7)]


def test_idl_and_windows_line_ends():
    with pytest.raises(SchemaParseError, match="IDL"):
        msgdef.parse_definition("a/msg/B", f"int32 x\n{SEP}\nIDL: a/msg/C\nmodule a {{}};\n")
    d = msgdef.parse_definition("a/msg/B", f"int32 x\r\n{SEP}\r\nMSG: a/C\r\nint8 y\r\n")
    assert set(d.types) == {"a/msg/B"}  # a/C is not used by a/B: left out


# -- the bounds in front of rosbags (issue 18: schema work bounded) ----------------------
@pytest.mark.parametrize(
    ("text", "match"),
    [
        # rosbags' code generators write code per element of such an array
        (f"x/N[1000000000] n\n{SEP}\nMSG: x/N\n", "T.n takes the schema past 4096 fields"),
        ("string[5000] s\n", r"string\[5000\]"),
        ("".join(f"int32 f{i}\n" for i in range(5000)), "T.f4096 takes the schema past"),
        # rosbags' get_msgdef recurses into nested types
        ("x/T again\n", "type x/msg/T contains itself"),
        (f"x/A a\n{SEP}\nMSG: x/A\nx/B[] b\n{SEP}\nMSG: x/B\nx/A a\n", "x/msg/A contains itself"),
        (
            "x/T1 x\n" + "".join(f"{SEP}\nMSG: x/T{i}\nx/T{i + 1} x\n" for i in range(1, 600)),
            "nested more than 64 levels deep",
        ),
        ("int32 a\n" * 200_000, "more than 1048576"),
    ],
)
def test_schema_bounds(text, match):
    t0 = time.perf_counter()
    with pytest.raises((SchemaParseError, UnknownSchemaError), match=match):
        msgdef.parse_definition("x/msg/T", text)
    assert time.perf_counter() - t0 < 5.0


def test_within_the_bounds_is_accepted():
    chain = "x/T1 x\n" + "".join(f"{SEP}\nMSG: x/T{i}\nx/T{i + 1} x\n" for i in range(1, 63))
    d = msgdef.parse_definition("x/msg/T", chain + f"{SEP}\nMSG: x/T63\nint32 y\n")
    assert len(d.types) == 64
    d = msgdef.parse_definition("x/msg/T", f"x/N[4000] n\n{SEP}\nMSG: x/N\n")
    assert set(d.types) == {"x/msg/T", "x/msg/N"}


def test_unused_blocks_are_not_kept():
    junk = "".join(f"{SEP}\nMSG: x/J{i}\nint32 a\n" for i in range(2000))
    d = msgdef.parse_definition("x/msg/T", "int32 a\n" + junk)
    assert list(d.types) == ["x/msg/T"]


def test_bag_package_needs_no_rclpy():
    """Bags are read and written on a laptop without ROS: disk_flutter_ros.bag must not
    import rclpy (nor the ros/ adapter)."""
    import subprocess

    code = (
        "import sys, disk_flutter_ros.bag as b\n"
        "from disk_flutter_ros.bag import reader, writer, schemas, cdr, msgdef, qos\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')"
        " or m.startswith('disk_flutter_ros.ros')]\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
