"""The project's exception hierarchy: one root, specific subclasses.

Every subclass also inherits the built-in exception a caller would naturally catch
(``ValueError``, ``OSError``), so generic handlers keep working.
"""

from __future__ import annotations


class DiskFlutterError(Exception):
    """Root of every error raised on purpose by disk_flutter_ros."""


#: Longest text of a value quoted in an error message (a 2-million-element TOML array is
#: named by its start, not echoed as a 10 MB line).
MAX_VALUE_TEXT = 200


def short_repr(value: object, limit: int = MAX_VALUE_TEXT) -> str:
    """``repr(value)``, cut to ``limit`` characters (with the length it had) if longer.
    Containers are cut before their whole text is built."""
    if isinstance(value, list | tuple | dict | set) and len(value) > limit:
        kind = type(value).__name__
        head = list(value)[:8] if not isinstance(value, dict) else list(value.items())[:8]
        return f"{_cut(repr(head), limit)[:-1]}, ...] ({kind} of {len(value)} items)"
    if isinstance(value, str | bytes) and len(value) > limit:
        return f"{repr(value[:limit])[:-1]}... ({len(value)} characters)"
    try:
        text = repr(value)
    except (RecursionError, ValueError):
        return f"<{type(value).__name__}>"
    return _cut(text, limit)


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def printable(text: str) -> str:
    """``text`` with control characters (ANSI escapes, newlines, carriage returns, ...)
    written as escapes, so a name read from a file cannot rewrite a terminal's screen or
    fake a line of output."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


class ConfigError(DiskFlutterError, ValueError):
    """A configuration or model field is missing, mistyped or out of range.

    The message names the field (dotted path) and the offending value (its start, if long).
    """

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {short_repr(value)}: {reason}")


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
