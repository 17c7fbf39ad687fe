"""The project's exception hierarchy: one root, specific subclasses.

Every subclass also inherits the built-in exception a caller would naturally catch
(``ValueError``, ``OSError``), so generic handlers keep working.
"""

from __future__ import annotations


class DiskFlutterError(Exception):
    """Root of every error raised on purpose by disk_flutter_ros."""


class ConfigError(DiskFlutterError, ValueError):
    """A configuration or model field is missing, mistyped or out of range.

    The message names the field (dotted path) and the offending value.
    """

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {value!r}: {reason}")


class UsageError(DiskFlutterError, ValueError):
    """A command-line argument is wrong (the message names the flag and the value)."""


class DiskFileError(DiskFlutterError, OSError):
    """A disk description file cannot be read or parsed."""


class MapError(DiskFlutterError, ValueError):
    """A flutter map file is missing, corrupt, of another schema version or another disk."""


class SolverError(DiskFlutterError, ArithmeticError):
    """The numerics failed (non-finite matrices, an eigen solve that did not converge)."""


class MissingDependencyError(DiskFlutterError, ImportError):
    """A command needs an optional dependency (an extra) that is not installed."""


class RosUnavailableError(MissingDependencyError):
    """A command needs ROS 2 (rclpy, the standard and the project's messages), not installed."""
