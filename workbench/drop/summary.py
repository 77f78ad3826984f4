"""The drop's summary: peak force under each measurement model and the other outcomes.

Definitions (all from the per-output record, so their time resolution is the output interval):

- ``peak_force_N``: ``instantaneous`` the largest compressive plate force over every step;
  ``sampled`` the largest at outputs ``sampled_interval`` apart, the mean over save phases
  (``sampled_phases_N`` gives its spread: mean, sd, min, max, phase0); ``tekscan`` the virtual sensor read
  by multiplexing rows, its peak frame force averaged over frame phases (``tekscan_phases_N``);
  ``tekscan_frame_average`` the same mat read as frame averages (``tekscan_frame_average_phases_N``).
- ``impulse_Ns``: compressive impulse on the plate over the whole run.
- ``contact_duration_s``: length of the first contact, from the first output interval in which the pot
  touches the plate to the last one of that unbroken run of intervals.
- ``load_duration_s``: how long the plate carries the pot's load: from the first to the last output at
  which the plate force is at least ``LOAD_FRACTION`` of its largest output value. Unlike the contact
  duration it is neither cut short by a bottom layer of spheres bouncing off nor stretched by a loose
  sphere resting on the plate after the pot has left.
- ``rebound_height_m``: how high the pot's mass centre rises after the first contact, above where it was
  when the contact began; ballistically extrapolated (exact under gravity alone) if the pot is still
  rising when the run ends; 0 if it never leaves the plate.
- ``bonds_broken_fraction``: bonds broken at the end / bonds formed; ``unbonded_particle_count``: particles
  that formed no bond.
- ``measurement_model``: the model the card's calibration matched (its evidence), else the one its target
  names; ``target_measurement_model``: how the target was measured.
- ``relative_error_pct``: 100 (simulated - target) / target, the simulated force read with
  ``measurement_model`` (the headline); ``relative_error_by_model_pct``: the same under every model.
"""

from __future__ import annotations

import math

import numpy as np

#: numeric summary entries that replicate statistics are taken of (nested dicts: one level)
STAT_KEYS = (
    "peak_force_N",
    "sampled_phases_N",
    "tekscan_phases_N",
    "tekscan_frame_average_phases_N",
    "impulse_Ns",
    "contact_duration_s",
    "load_duration_s",
    "rebound_height_m",
    "max_sensel_pressure_Pa",
    "bonds_broken_fraction",
    "relative_error_pct",
    "relative_error_by_model_pct",
    "particle_count",
    "unbonded_particle_count",
    "pot_mass_kg",
)


#: the load duration counts the outputs at which the plate force is at least this fraction of its peak
LOAD_FRACTION = 0.1


def load_duration(normal_force: np.ndarray, output_interval: float) -> float | None:
    """Time from the first to the last output with force >= LOAD_FRACTION x the largest, s (None: no load).

    ``normal_force`` (n_out,) N at the outputs, ``output_interval`` s."""
    f = np.asarray(normal_force, dtype=np.float64)
    if f.size == 0 or not f.max() > 0.0:
        return None
    loaded = np.flatnonzero(f >= LOAD_FRACTION * f.max())
    return float((loaded[-1] - loaded[0]) * output_interval)


def contact_window(peak_normal_force: np.ndarray) -> tuple[int, int] | None:
    """Output indices (first, last) of the first unbroken run of intervals with contact, or None."""
    touching = np.asarray(peak_normal_force) > 0.0
    hits = np.flatnonzero(touching)
    if hits.size == 0:
        return None
    first = int(hits[0])
    gaps = np.flatnonzero(~touching[first:])
    last = first + int(gaps[0]) - 1 if gaps.size else touching.size - 1
    return first, last


def rebound_height(
    com_z: np.ndarray,
    com_vz: np.ndarray,
    window: tuple[int, int] | None,
    touching: np.ndarray,
    gravity: float,
) -> float:
    """Rise of the mass centre after the first contact (see the module docstring), m."""
    if window is None:
        return 0.0
    first, last = window
    if last >= com_z.size - 1:
        return 0.0
    start = com_z[max(first - 1, 0)]
    after = np.arange(last + 1, com_z.size)
    later_contact = after[touching[after]]
    stop = int(later_contact[0]) if later_contact.size else com_z.size
    z = com_z[last + 1 : stop]
    apex = float(z.max())
    if stop == com_z.size and com_vz[-1] > 0:  # still rising when the run ends: free flight to the apex
        apex = max(apex, float(com_z[-1] + com_vz[-1] ** 2 / (2.0 * gravity)))
    return max(apex - float(start), 0.0)


def relative_error(summary: dict, model: str | None, target: float | None) -> float | None:
    """100 (simulated - target) / target under ``model``, or None when the card has no target."""
    if model is None or target is None:
        return None
    return 100.0 * (summary["peak_force_N"][model] - target) / target


def _mean_sd(values: list[float]) -> dict:
    a = np.asarray(values, dtype=np.float64)
    sd = float(a.std(ddof=1)) if a.size > 1 else 0.0
    return {"mean": float(a.mean()), "sd": sd, "values": [float(x) for x in a]}


def replicate_statistics(summaries: list[dict]) -> dict:
    """Mean, sample standard deviation and each value of the numeric entries over replicates."""
    stats: dict = {}
    for key in STAT_KEYS:
        first = summaries[0].get(key)
        if isinstance(first, dict):
            stats[key] = {
                sub: _mean_sd([s[key][sub] for s in summaries])
                for sub in first
                if all(s[key].get(sub) is not None for s in summaries)
            }
        elif first is not None and all(s.get(key) is not None for s in summaries):
            stats[key] = _mean_sd([s[key] for s in summaries])
    return stats


def combine_replicates(summaries: list[dict]) -> dict:
    """One summary for several replicates: the first's settings, numeric entries by their means, and
    ``replicates``: the count, the seeds and ``statistics`` (mean, sd, values per entry)."""
    if len(summaries) == 1:
        return summaries[0]
    stats = replicate_statistics(summaries)
    combined = dict(summaries[0])
    for key, value in stats.items():
        if isinstance(summaries[0][key], dict):
            combined[key] = {sub: v["mean"] for sub, v in value.items()}
        else:
            combined[key] = value["mean"]
    combined["seed"] = None
    combined["replicates"] = {
        "count": len(summaries),
        "seeds": [s["seed"] for s in summaries],
        "statistics": stats,
    }
    return combined


def finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None
