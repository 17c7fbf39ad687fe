"""Live flutter monitoring: pure, streaming, time injected (no ROS, no MCAP, no clock).

``Monitor(fmap, config)`` takes speed samples and probe frames and returns an
``Assessment`` at each ``update(now_ns)``.
"""

from .assessment import Assessment, Peak, Recommendation
from .config import MonitorConfig
from .monitor import Monitor
from .spectrum import Spectrum

__all__ = ["Assessment", "Monitor", "MonitorConfig", "Peak", "Recommendation", "Spectrum"]
