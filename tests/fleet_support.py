"""What the fleet tests share: the CLI's environment and the per-bag keys of the analysis."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from rosproc import REPO

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
ENV["PYTHONPATH"] = os.pathsep.join([str(REPO), ENV.get("PYTHONPATH", "")])
BIN = Path(sys.executable).parent
#: The per-bag keys of the analysis itself: equal to a serial replay's, and unchanged by
#: ``--calibrate-fit``.
COMPARED = (
    "saw",
    "shift",
    "message_counts",
    "worst_state",
    "zones_entered",
    "errors",
    "time_in_state_s",
    "lockins",
    "alarms",
    "worst_amplitude_m",
    "duration_s",
    "modes",
)
