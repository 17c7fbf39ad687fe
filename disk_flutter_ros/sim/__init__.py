"""The simulated saw: the solver's modal model integrated in time (numpy/scipy only).

No ROS, no MCAP: :class:`Simulator` yields plain :class:`SpeedSample` and
:class:`ProbeFrameData` events that the ROS and bag layers publish or write.

Modules: :mod:`.config` (SimConfig, ProbeFault), :mod:`.profile` (speed-profile
language), :mod:`.integrator` (exact block integration of the modal model),
:mod:`.excitation` (random forces), :mod:`.drive` (achieved speed, lock-in),
:mod:`.probes` (probes, runout, faults), :mod:`.events`, :mod:`.simulator`,
:mod:`.truth` (expected states), :mod:`.scenarios`, :mod:`.recording` (events -> arrays).
"""

from .config import FAULT_KINDS, ProbeFault, SimConfig
from .events import ProbeFrameData, SimEvent, SpeedSample
from .probes import Probe, default_probes
from .profile import Segment, SpeedProfile, load_profile, parse_profile, profile_from_data
from .recording import Recording, collect
from .scenarios import SCENARIOS, Scenario, build_scenario
from .simulator import RunLog, Simulator

__all__ = [
    "FAULT_KINDS",
    "SCENARIOS",
    "Probe",
    "ProbeFault",
    "ProbeFrameData",
    "Recording",
    "RunLog",
    "Scenario",
    "Segment",
    "SimConfig",
    "SimEvent",
    "Simulator",
    "SpeedProfile",
    "SpeedSample",
    "build_scenario",
    "collect",
    "default_probes",
    "load_profile",
    "parse_profile",
    "profile_from_data",
]
