"""Message classes from type names ("pkg/msg/Type"), without rosidl_runtime_py."""

from __future__ import annotations

import importlib
from typing import Any

from ..errors import DiskFlutterError


def message_class(type_name: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type`` (or ``pkg/Type``)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise DiskFlutterError(f"message type {type_name!r}: expected pkg/msg/Type")
    try:
        module = importlib.import_module(f"{parts[0]}.{parts[1]}")
        return getattr(module, parts[2])
    except (ImportError, AttributeError) as exc:
        raise DiskFlutterError(f"message type {type_name!r} is not installed: {exc}") from exc
