"""A virtual Tekscan 5250 tactile pressure mat lying on a plane wall.

The real sensor (paper section 2.3): 245.9 x 245.9 mm, 44 x 44 sensels (3.2 sensels/cm^2),
0-0.179 MPa, scanned at up to 100 Hz. A matrix sensor is read by multiplexing: the electronics
drive one row at a time and read its sensels, so each sensel is sampled once per frame, at its own
instant of the scan; the film does not integrate force over the frame. Two readings are offered:

- ``multiplexed`` (the ``tekscan`` measurement model): row ``r`` of a frame starting at ``t0`` is
  the force at ``t0 + r * scan_time / rows`` (the mean over the output interval holding that instant,
  the finest the record resolves). ``scan_time`` defaults to the frame period (the electronics
  scanning continuously at the top frame rate);
- ``frame_average`` (``tekscan_frame_average``): each frame reports the mean force over the frame
  period (the sensel's impulse increment over the frame / frame period). It can never exceed the
  impact impulse over one frame period, which rules it out for a reading above that.

In both, a sensel's pressure (force / sensel area) saturates at the top of the range and a frame's
total force is the sum of the saturated sensel forces. The frame grid's phase relative to the impact is
unknown in an experiment, so the peak over frames is reported for every phase the output resolution can
resolve (the first frame's start offset stepped over one full period): mean, spread, min, max.

Impulse reaches a sensel at the particle's contact point: the particle centre projected onto the
plate plane (:class:`SenselBinner`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.sensors.models import frame_boundaries, interval_ratio, phase_statistics

#: How the mat is read (see the module docstring).
READINGS = ("multiplexed", "frame_average")


@dataclass(frozen=True)
class TekscanSpec:
    """Geometry and range of the mat.

    ``sensel_count``: sensels along each side (44); ``width``: side of the sensing area, m (0.2459);
    ``frame_rate``: frames per second, Hz (100); ``saturation_pressure``: top of the range, Pa (0.179e6);
    ``scan_time``: time to scan all rows of one frame, s (None: the frame period; at most the period).
    """

    sensel_count: int = 44
    width: float = 0.2459
    frame_rate: float = 100.0
    saturation_pressure: float = 0.179e6
    scan_time: float | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.sensel_count, int) and self.sensel_count >= 1):
            raise ValueError(f"sensel_count must be a positive integer, got {self.sensel_count!r}")
        for name in ("width", "frame_rate", "saturation_pressure"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.scan_time is not None and not (
            np.isfinite(self.scan_time) and 0 <= self.scan_time <= self.frame_period * (1 + 1e-9)
        ):
            raise ValueError(
                f"scan_time must be in [0, {self.frame_period:g}] s (one frame period), "
                f"got {self.scan_time!r}"
            )

    @property
    def row_scan_time(self) -> float:
        """Time to scan all rows of a frame, s."""
        return self.frame_period if self.scan_time is None else self.scan_time

    @property
    def pitch(self) -> float:
        """Sensel side, m."""
        return self.width / self.sensel_count

    @property
    def sensel_area(self) -> float:
        """Area of one sensel, m^2."""
        return self.pitch**2

    @property
    def frame_period(self) -> float:
        """Time between frames, s."""
        return 1.0 / self.frame_rate


class SenselBinner:
    """Sorts per-particle normal impulses into the sensels of a mat on a plane.

    ``centre`` (3,) m: the mat's centre, on the plane; ``normal`` (3,): the plane normal (pointing to
    the particles); the mat's rows run along ``u``, its columns along ``v`` (an orthonormal in-plane
    pair built from the normal, world x and y for a horizontal plate).
    """

    def __init__(self, spec: TekscanSpec, centre, normal) -> None:
        self.spec = spec
        self.centre = np.asarray(centre, dtype=np.float64).reshape(3)
        n = np.asarray(normal, dtype=np.float64).reshape(3)
        norm = np.linalg.norm(n)
        if not norm > 0:
            raise ValueError("normal must be a non-zero 3-vector")
        self.normal = n / norm
        helper = np.array([1.0, 0.0, 0.0]) if abs(self.normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = helper - self.normal * (helper @ self.normal)
        self.u = u / np.linalg.norm(u)
        self.v = np.cross(self.normal, self.u)

    def sensel_index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row and column of the sensel under each point (n,3) m, and whether it lies on the mat."""
        d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.centre
        half = 0.5 * self.spec.width
        x = d @ self.u + half
        y = d @ self.v + half
        inside = (x >= 0) & (x < self.spec.width) & (y >= 0) & (y < self.spec.width)
        n = self.spec.sensel_count
        row = np.clip((y / self.spec.pitch).astype(np.int64), 0, n - 1)
        col = np.clip((x / self.spec.pitch).astype(np.int64), 0, n - 1)
        return row, col, inside

    def bin(self, points: np.ndarray, normal_impulse: np.ndarray) -> tuple[np.ndarray, float]:
        """Sum each particle's normal impulse (n,) N s into the sensel under its point (n,3) m.

        Returns ``(sensel impulse (sensel_count, sensel_count) N s, impulse that fell off the mat N s)``.
        """
        imp = np.asarray(normal_impulse, dtype=np.float64).reshape(-1)
        row, col, inside = self.sensel_index(points)
        n = self.spec.sensel_count
        flat = np.bincount(row[inside] * n + col[inside], weights=imp[inside], minlength=n * n)
        return flat.reshape(n, n), float(imp[~inside].sum())


@dataclass
class TekscanReading:
    """What the virtual mat reports for one run.

    ``phase`` (p,) s: start offsets of the frame grid, one per output step over a period;
    ``peak_force`` (p,) N: the largest frame force for each phase;
    ``frame_time`` (k,) s: end time of each frame of phase 0; ``frame_force`` (k,) N and
    ``frame_pressure`` (k, n, n) Pa (saturated): the frames of phase 0 (the pressure maps);
    ``max_sensel_pressure`` Pa: the largest sensel pressure over every frame of every phase;
    ``saturated`` bool: whether any sensel of any frame hit the top of the range.
    """

    phase: np.ndarray
    peak_force: np.ndarray
    frame_time: np.ndarray
    frame_force: np.ndarray
    frame_pressure: np.ndarray
    max_sensel_pressure: float
    saturated: bool

    def phase_statistics(self) -> dict[str, float]:
        """Mean, standard deviation, min, max and phase-0 value of the peak force over phases, N."""
        return phase_statistics(self.peak_force)


def _saturate(mean_force: np.ndarray, spec: TekscanSpec):
    """Saturated sensel pressures (k, n, n) Pa and frame forces (k,) N from mean sensel forces (k, n, n) N."""
    pressure = np.clip(mean_force / spec.sensel_area, 0.0, spec.saturation_pressure)  # compression only
    return pressure, pressure.sum(axis=(1, 2)) * spec.sensel_area


def _frame_average(cumulative: np.ndarray, ends: np.ndarray, m: int, output_interval: float) -> np.ndarray:
    """Mean sensel forces (k, n, n) N over the frame period before each frame end (padded indices)."""
    return (cumulative[ends] - cumulative[ends - m]) / (m * output_interval)


def _multiplexed(increments: np.ndarray, ends: np.ndarray, m: int, spec, output_interval: float):
    """Sensel forces (k, n, n) N with row ``r`` of each frame read at ``r * scan_time / rows`` after the
    frame start: the mean over the output interval holding that instant (padded indices)."""
    n = spec.sensel_count
    offset = np.floor(np.arange(n) * spec.row_scan_time / n / output_interval + 1e-9).astype(np.int64)
    rows = (ends[:, None] - m + 1) + np.minimum(offset, m - 1)[None, :]  # (k, n) padded output index
    return increments[rows, np.arange(n)[None, :], :] / output_interval


def read_tekscan(
    sensel_impulse: np.ndarray,
    output_interval: float,
    spec: TekscanSpec | None = None,
    reading: str = "multiplexed",
) -> TekscanReading:
    """Read the mat from per-output sensel impulse increments.

    ``sensel_impulse`` (n_out, n, n) N s: the normal impulse each sensel received between output
    ``i - 1`` and output ``i`` (row 0, at t = 0, is zero); ``output_interval`` s. The frame period must
    be a whole multiple of the output interval. ``reading``: "multiplexed" (the ``tekscan`` model) or
    "frame_average" (``tekscan_frame_average``); see the module docstring.
    """
    spec = spec or TekscanSpec()
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")
    inc = np.asarray(sensel_impulse, dtype=np.float64)
    n = spec.sensel_count
    if inc.ndim != 3 or inc.shape[1:] != (n, n):
        raise ValueError(f"sensel_impulse must have shape (n_out, {n}, {n}), got {inc.shape}")
    m = interval_ratio(spec.frame_period, output_interval, "frame period (1 / frame_rate)")
    padded_inc = np.concatenate([np.zeros((m, n, n)), inc])
    cumulative = np.cumsum(padded_inc, axis=0) if reading == "frame_average" else None
    peaks = np.zeros(m)
    max_pressure = 0.0
    saturated = False
    nominal = None
    for p in range(m):
        ends = frame_boundaries(inc.shape[0], m, p)[1:]
        if reading == "frame_average":
            mean_force = _frame_average(cumulative, ends, m, output_interval)
        else:
            mean_force = _multiplexed(padded_inc, ends, m, spec, output_interval)
        pressure, force = _saturate(mean_force, spec)
        if force.size:
            peaks[p] = force.max()
            max_pressure = max(max_pressure, float(pressure.max()))
            saturated = saturated or bool((pressure >= spec.saturation_pressure).any())
        if p == 0:
            nominal = ((ends - m) * output_interval, force, pressure)
    return TekscanReading(
        phase=np.arange(m) * output_interval,
        peak_force=peaks,
        frame_time=nominal[0],
        frame_force=nominal[1],
        frame_pressure=nominal[2],
        max_sensel_pressure=max_pressure,
        saturated=saturated,
    )
