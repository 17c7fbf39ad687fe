"""``python -m disk_flutter_ros.dashboard [--map ...] [--namespace ...] [--ros-args ...]``."""

import sys

from .app import main

sys.exit(main())
