"""What the simulator emits: speed samples and probe frames (plain data, no ROS types)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class SpeedSample:
    """The measured spindle speed at one instant.

    Parameters
    ----------
    stamp_ns : int
        Time of the measurement, ns (``SimConfig.start_ns`` + time since the profile start).
    speed_rpm : float
        Achieved disk speed, rpm.
    """

    stamp_ns: int
    speed_rpm: float


@dataclass(frozen=True, eq=False)
class ProbeFrameData:
    """One frame of evenly spaced samples of one probe.

    Parameters
    ----------
    probe_id : str
    stamp_ns : int
        Time of the FIRST sample, ns; sample k was taken at stamp_ns + k / sample_rate_hz.
    sample_rate_hz : float
    radius_m, angle_rad : float
        The probe's position (space-fixed).
    samples_m : numpy.ndarray of float32
        Lateral displacement, m (NaN where the probe produced no reading).
    """

    probe_id: str
    stamp_ns: int
    sample_rate_hz: float
    radius_m: float
    angle_rad: float
    samples_m: npt.NDArray[np.float32]


SimEvent = SpeedSample | ProbeFrameData
