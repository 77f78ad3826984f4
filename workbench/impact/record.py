"""Rerun recording of one impact condition: the pot (from the drop's recorder) and the part coloured
by contact pressure as vertex colours (each vertex takes the largest pressure of the triangles around
it; viridis from 0 to the run's largest triangle pressure) at the outputs the recorder logs the
particles at (its stride and the last output; the triangles once, static), the part coloured by its
peak pressure over the whole run (``peak/part``, static), and the part's force against time at every
output."""

from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from workbench.impact.timing import simulated_duration
from workbench.recording import RerunRecorder, output_count
from workbench.recording.colormap import viridis
from workbench.recording.rerun_recorder import TIMELINE

PART_ENTITY = "world/part"
PEAK_ENTITY = "peak/part"


def blueprint() -> rrb.Blueprint:
    """A 3D view of pot and part (pressure colours), the part's peak-pressure map, the force plot."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="pot and part (pressure colours)"),
            rrb.Vertical(
                rrb.Spatial3DView(origin="peak", name="peak pressure over the run"),
                rrb.TimeSeriesView(origin="force", name="force on the part (N)"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def part_recorder(path, pc, model) -> RerunRecorder:
    """A recorder for the condition ``pc`` (a PreparedCondition), before the run; the particles on the
    default stride for the run's outputs."""
    speed = float(np.linalg.norm(pc.impact_velocity))
    return RerunRecorder(
        path,
        particle_radius=model.particle_radius,
        bond_pairs=model.bond_pairs,
        application_id="workbench-impact",
        blueprint=blueprint(),
        speed_max=max(speed, 1e-6) if math.isfinite(speed) else None,
        output_count=output_count(simulated_duration(pc), pc.drop.output_interval),
    )


def vertex_values(faces: np.ndarray, values: np.ndarray, vertex_count: int) -> np.ndarray:
    """Per-vertex values (v,): the largest of the triangles' values (f,) around each vertex."""
    out = np.zeros(vertex_count)
    for k in range(3):
        np.maximum.at(out, faces[:, k], values)
    return out


def record_pressure(recorder: RerunRecorder, pc, arrays: dict, summary: dict) -> None:
    """Log the part with pressure vertex colours at the recorder's particle outputs, the force curves
    (every output) and a summary note."""
    faces = pc.part.faces
    times = arrays["time"]
    pressure = arrays["triangle_pressure"]
    vmax = max(float(pressure.max()), 1e-9)
    motion_time = pc.condition.phase_ms * 1e-3 - pc.touch_time
    recorder.rec.log(
        PART_ENTITY, rr.Mesh3D.from_fields(triangle_indices=np.asarray(faces, dtype=np.uint32)), static=True
    )
    for k in recorder.frame_indices(len(times)):
        t = float(times[k])
        vertices = pc.part.at(motion_time + t)[0]
        colours = viridis(vertex_values(faces, pressure[k], len(vertices)), 0.0, vmax)
        recorder.rec.set_time(TIMELINE, duration=t)
        recorder.rec.log(
            PART_ENTITY,
            rr.Mesh3D.from_fields(
                vertex_positions=np.asarray(vertices, dtype=np.float32), vertex_colors=colours
            ),
        )
    rest = pc.part.at(motion_time)[0]
    peak = vertex_values(faces, pressure.max(axis=0), len(rest))
    recorder.rec.log(
        PEAK_ENTITY,
        rr.Mesh3D(
            vertex_positions=np.asarray(rest, dtype=np.float32),
            triangle_indices=np.asarray(faces, dtype=np.uint32),
            vertex_colors=viridis(peak, 0.0, vmax),
        ),
        static=True,
    )
    recorder.log_series("force/peak", times, arrays["wall_peak_force"], name="peak |F| per interval")
    recorder.log_series(
        "force/mean", times, np.linalg.norm(arrays["wall_mean_force"], axis=1), name="mean |F| per interval"
    )
    lines = [
        f"# Impact on {summary['part']}",
        "",
        f"- condition: {pc.condition.label()}",
        f"- peak force: {summary['peak_force_N']:.3f} N",
        f"- largest pressure: {summary['max_pressure_Pa']:.4g} Pa (colour scale top)",
        f"- bonds broken: {100 * summary['bonds_broken_fraction']:.2f} %",
    ]
    recorder.log_text("summary", "\n".join(lines))
