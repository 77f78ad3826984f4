"""Measurement models for wall forces: what a sensor or a post-processor would report.

- :mod:`workbench.sensors.models`: the ``instantaneous`` (max over every step) and ``sampled``
  (max over outputs at an interval, over save phases) peak force, and frame averages of a cumulative
  impulse;
- :mod:`workbench.sensors.tekscan`: a virtual Tekscan 5250 pressure mat (44 x 44 sensels, read by
  multiplexing rows or as frame averages, saturating), with its peak force over frame phases and a
  pressure map per frame.

Everything here is plain numpy on arrays the engine reports; nothing depends on Warp.
"""

from workbench.sensors.models import (
    MEASUREMENT_MODELS,
    frame_average_forces,
    instantaneous_peak,
    phase_statistics,
    sampled_peak,
    sampled_phase_peaks,
)
from workbench.sensors.tekscan import (
    READINGS,
    SenselBinner,
    TekscanReading,
    TekscanSpec,
    read_tekscan,
)

__all__ = [
    "MEASUREMENT_MODELS",
    "READINGS",
    "SenselBinner",
    "TekscanReading",
    "TekscanSpec",
    "frame_average_forces",
    "instantaneous_peak",
    "phase_statistics",
    "read_tekscan",
    "sampled_peak",
    "sampled_phase_peaks",
]
