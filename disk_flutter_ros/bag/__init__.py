"""rosbag2-compatible MCAP bags: write, read, summarize. Needs no rclpy (mcap + numpy).

>>> from disk_flutter_ros.bag import BagWriter, read_messages
>>> with BagWriter("run.mcap") as w:
...     w.write("/saw1/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed", msg, t_ns)
>>> for topic, type_name, t_ns, msg in read_messages("run.mcap"):
...     ...
"""

from .errors import (
    BagClosedError,
    BagError,
    BagExistsError,
    BagFormatError,
    BagNotFoundError,
    BagWriteError,
    CorruptChunkError,
    SchemaParseError,
    SerializationError,
    TruncatedBagError,
    UnknownSchemaError,
    UnsupportedCompressionError,
)
from .reader import (
    BagMessage,
    BagReader,
    BagSummary,
    RawMessage,
    TopicInfo,
    read_messages,
    read_metadata,
    read_raw_messages,
    summary,
)
from .writer import PROJECT_METADATA, ROSBAG2_METADATA, BagWriter

__all__ = [
    "PROJECT_METADATA",
    "ROSBAG2_METADATA",
    "BagClosedError",
    "BagError",
    "BagExistsError",
    "BagFormatError",
    "BagMessage",
    "BagNotFoundError",
    "BagReader",
    "BagSummary",
    "BagWriteError",
    "BagWriter",
    "CorruptChunkError",
    "RawMessage",
    "SchemaParseError",
    "SerializationError",
    "TopicInfo",
    "TruncatedBagError",
    "UnknownSchemaError",
    "UnsupportedCompressionError",
    "read_messages",
    "read_metadata",
    "read_raw_messages",
    "summary",
]
