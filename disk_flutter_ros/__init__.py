"""disk_flutter_ros: flutter prediction and live monitoring of guided splined circular saws."""

__version__ = "0.1.0"
