"""Peak-force measurement models on a wall's force record (docs/architecture.md, measurement models).

The engine reports, at every output ``i`` (times ``t_i = i * output_interval``, ``t_0 = 0``):
the largest normal force over the steps since the previous output, the force at the output
step, and the cumulative impulse (summed every step). From these:

- ``instantaneous``: the largest normal force over every step (max of the per-output peaks);
- ``sampled``: the largest force seen at outputs spaced ``sample_interval`` apart, as a DEM
  post-processor that saves data at that interval reports it. Where the save grid falls relative to
  the impact is an accident, so the reading is reported over every save phase the output resolves
  (:func:`sampled_phase_peaks`); the headline is the mean over phases;
- ``tekscan``: the virtual Tekscan 5250, read as the real sensor is, by multiplexing: each sensel row
  is sampled once per frame at its own instant of the scan (:mod:`workbench.sensors.tekscan`);
- ``tekscan_frame_average``: the same mat if each frame integrated the force over the whole frame
  period (from the cumulative impulse). Kept as a named option: it can never exceed the impulse of
  the impact divided by one frame period, so it cannot explain a sensor reading above that.
"""

from __future__ import annotations

import numpy as np

#: The measurement models a drop reports; a material card's target names one of them.
MEASUREMENT_MODELS: tuple[str, ...] = ("instantaneous", "sampled", "tekscan", "tekscan_frame_average")

_RATIO_TOLERANCE = 1e-6  # relative slack when checking that one interval is a multiple of another


def interval_ratio(interval: float, output_interval: float, name: str) -> int:
    """``interval / output_interval`` as an integer >= 1, or a ValueError naming ``name``.

    Both in seconds. Frame periods and sampling intervals must be whole multiples of the
    output interval, since the record is only known at the outputs.
    """
    if not (np.isfinite(output_interval) and output_interval > 0):
        raise ValueError(f"output_interval must be a positive number of seconds, got {output_interval!r}")
    if not (np.isfinite(interval) and interval > 0):
        raise ValueError(f"{name} must be a positive number of seconds, got {interval!r}")
    ratio = interval / output_interval
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > _RATIO_TOLERANCE * max(ratio, 1.0):
        raise ValueError(
            f"{name} ({interval * 1e3:g} ms) must be a whole multiple of the output interval "
            f"({output_interval * 1e3:g} ms)"
        )
    return n


def instantaneous_peak(peak_normal_force: np.ndarray) -> tuple[float, int]:
    """The largest normal force over every step and the output index where it fell.

    ``peak_normal_force``: (n_out,) N, the per-output maxima over the steps since the previous output.
    Returns ``(force N, output index)``; (0.0, 0) for an empty record.
    """
    f = np.asarray(peak_normal_force, dtype=np.float64).reshape(-1)
    if f.size == 0:
        return 0.0, 0
    i = int(np.argmax(f))
    return float(f[i]), i


def sampled_peak(
    normal_force: np.ndarray, output_interval: float, sample_interval: float
) -> tuple[float, int]:
    """The largest force at the outputs ``0, k, 2k, ...`` with ``k = sample_interval / output_interval``.

    ``normal_force``: (n_out,) N, the force at each output step; intervals in seconds.
    Returns ``(force N, output index)``.
    """
    k = interval_ratio(sample_interval, output_interval, "sample_interval")
    f = np.asarray(normal_force, dtype=np.float64).reshape(-1)
    if f.size == 0:
        return 0.0, 0
    samples = f[::k]
    j = int(np.argmax(samples))
    return float(samples[j]), j * k


def sampled_phase_peaks(
    normal_force: np.ndarray, output_interval: float, sample_interval: float
) -> np.ndarray:
    """The ``sampled`` peak for every save phase: entry ``p`` is the largest force at the outputs
    ``p, p + k, p + 2k, ...`` (``k = sample_interval / output_interval``, ``0 <= p < k``).

    ``normal_force``: (n_out,) N at each output; intervals in s. Returns (k,) N (zeros for an empty record).
    """
    k = interval_ratio(sample_interval, output_interval, "sample_interval")
    f = np.asarray(normal_force, dtype=np.float64).reshape(-1)
    if f.size == 0:
        return np.zeros(k)
    return np.array([f[p::k].max() if p < f.size else 0.0 for p in range(k)])


def phase_statistics(peaks: np.ndarray) -> dict[str, float]:
    """Mean, standard deviation, min, max and phase-0 value of per-phase peak forces (p,) N."""
    p = np.asarray(peaks, dtype=np.float64)
    return {
        "mean": float(p.mean()),
        "sd": float(p.std()),
        "min": float(p.min()),
        "max": float(p.max()),
        "phase0": float(p[0]),
    }


def frame_boundaries(output_count: int, frames_per_period: int, phase_step: int) -> np.ndarray:
    """Output indices bounding the frames of one phase, in a record padded with one period of zeros.

    The record (``output_count`` outputs) is preceded by ``frames_per_period`` outputs of silence
    (nothing touches before the run starts), so index ``k`` here is output ``k - frames_per_period``.
    Frames start at ``phase_step + j * frames_per_period`` and must end inside the record.
    Returns (n_frames + 1,) int indices into the padded record.
    """
    last = output_count - 1 + frames_per_period
    return np.arange(phase_step, last + 1, frames_per_period, dtype=np.int64)


def frame_average_forces(
    cumulative_impulse: np.ndarray, output_interval: float, frame_period: float, phase_step: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Mean force over each frame: (impulse at frame end - impulse at frame start) / frame period.

    ``cumulative_impulse``: (n_out,) N s, the cumulative normal impulse at each output (zero at t=0,
    and taken as zero before it). Frame boundaries fall at ``phase_step * output_interval`` modulo the
    frame period; only frames that end within the record count.
    Returns ``(frame_end_time (n_frames,) s, frame_force (n_frames,) N)``.
    """
    m = interval_ratio(frame_period, output_interval, "frame_period")
    if not 0 <= phase_step < m:
        raise ValueError(f"phase_step must be in [0, {m}), got {phase_step}")
    imp = np.asarray(cumulative_impulse, dtype=np.float64).reshape(-1)
    padded = np.concatenate([np.zeros(m), imp])
    b = frame_boundaries(imp.size, m, phase_step)
    force = np.diff(padded[b]) / (m * output_interval)
    end_time = (b[1:] - m) * output_interval
    return end_time, force
