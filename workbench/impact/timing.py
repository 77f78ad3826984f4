"""How long one impact condition is simulated; shared by `condition.py` (the run) and `record.py` (which
sizes its recording before the run), so that neither imports the other."""

from __future__ import annotations

import math
from typing import Any


def simulated_duration(pc: Any) -> float:
    """Touch time plus the time after it, in whole output intervals, s (`pc`: a
    `workbench.impact.condition.PreparedCondition`)."""
    dt = pc.drop.output_interval
    return math.ceil((pc.touch_time + pc.drop.after_impact) / dt - 1e-9) * dt
