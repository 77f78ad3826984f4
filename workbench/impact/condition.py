"""One condition of an impact study: one pot (one packing seed) thrown at one part, simulated and measured.

The pot is built by the drop study (``workbench.drop``: card resolution, packing, density scaling,
tilt; :func:`workbench.drop.scene.pot_particles`), then aimed at the part (:mod:`.placement`). In
``drop_height_mm`` conditions the pot falls along -z and touches the part at sqrt(2 g h); in
``impact_velocity_m_s`` conditions it starts with that velocity, corrected to first order for gravity
over the short start gap so that it is the velocity at the touch.
"""

from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from materials import Library, MaterialCard
from workbench import __version__
from workbench.drop import DropConfig, resolve
from workbench.drop.scene import finalize_model, pot_particles, pot_scene
from workbench.drop.setup import DropError, ResolvedDrop
from workbench.impact.metrics import ImpactRecord, damage, impact_metrics, motion_metrics, triangle_maps
from workbench.impact.parts import PartGeometry, PhasedMotion, build_part, triangle_geometry
from workbench.impact.placement import MissError, place
from workbench.impact.spec import ImpactError, PartSpec, PotSpec, SimulationSpec
from workbench.impact.timing import simulated_duration

#: the part's wall name in the engine scene and the result files
PART_WALL = "part"


@dataclass(frozen=True)
class Condition:
    """One point of the grid. ``height_mm`` or ``velocity_m_s`` (3,) m/s; ``offset_mm`` (2,) mm."""

    part: str
    height_mm: float | None
    velocity_m_s: tuple[float, float, float] | None
    tilt_deg: float
    offset_mm: tuple[float, float]
    phase_ms: float
    replicate: int

    def label(self) -> str:
        severity = (
            f"h={self.height_mm:g}mm"
            if self.height_mm is not None
            else "v=(" + ",".join(f"{x:g}" for x in self.velocity_m_s) + ")m/s"
        )
        return (
            f"{self.part} {severity} tilt={self.tilt_deg:g}deg offset=({self.offset_mm[0]:g},"
            f"{self.offset_mm[1]:g})mm phase={self.phase_ms:g}ms rep={self.replicate}"
        )


def drop_config(pot: PotSpec, sim: SimulationSpec, part_card, cond: Condition, pot_card=None) -> DropConfig:
    """The drop settings that build this condition's pot (the part's card stands in for the plate)."""
    height = cond.height_mm
    if height is None:  # the drop only needs a height to start the fall; the velocity is replaced
        height = max(1.0, 2.0 * sim.start_gap_mm)
    return DropConfig(
        card=pot_card if pot_card is not None else pot.card,
        plate_card=part_card,
        height_mm=height,
        tilt_deg=cond.tilt_deg,
        tilt_axis=pot.tilt_axis,
        particle_radius_mm=pot.particle_radius_mm,
        contact_radius_mm=pot.contact_radius_mm,
        packing=pot.packing,
        assembly=pot.assembly,
        seed=pot.seed,
        start_gap_mm=sim.start_gap_mm,
        after_impact_ms=sim.after_impact_ms,
        output_interval_ms=sim.output_interval_ms,
        sampled_interval_ms=sim.output_interval_ms,
        frame_rate_hz=1e3 / sim.output_interval_ms,
        time_step_s=sim.time_step_s,
        rayleigh_fraction=sim.rayleigh_fraction,
        damping=sim.damping,
        rolling=sim.rolling,
        gravity_m_s2=sim.gravity_m_s2,
        device=sim.device,
    )


@dataclass
class PreparedCondition:
    """Everything of one condition up to the engine model, SI (see :func:`prepare`)."""

    condition: Condition
    drop: ResolvedDrop
    part: PartGeometry
    position: np.ndarray  # (n,3) m at the start
    velocity: np.ndarray  # (n,3) m/s at the start
    radius: np.ndarray  # (n,) m
    body_position: np.ndarray  # (n,3) m, pot frame (mass centre at origin, untilted)
    bond_pairs: np.ndarray  # (m,2)
    particle_density: float  # kg/m^3
    pot_mass: float  # kg
    touch_time: float  # s from the start to the first touch
    impact_velocity: np.ndarray  # (3,) m/s at the touch
    seed: int


def direction(cond: Condition) -> np.ndarray:
    """Unit vector (3,) the pot travels along: -z for drop heights, else the impact velocity's."""
    if cond.velocity_m_s is None:
        return np.array([0.0, 0.0, -1.0])
    v = np.asarray(cond.velocity_m_s, dtype=float)
    return v / np.linalg.norm(v)


def prepare(
    part_spec: PartSpec,
    pot: PotSpec,
    sim: SimulationSpec,
    cond: Condition,
    library: Library | None = None,
    pot_card: MaterialCard | None = None,
    part_card: MaterialCard | None = None,
    part: PartGeometry | None = None,
) -> PreparedCondition:
    """Pack the pot, aim it at the part and give it its start state; raises ImpactError on bad input."""
    cfg = drop_config(pot, sim, part_card or part_spec.card, cond, pot_card)
    try:
        rd = resolve(cfg, library)
    except DropError as err:
        raise ImpactError(f"{cond.label()}: {err}") from None
    part = part or build_part(part_spec)
    seed = pot.seed + cond.replicate
    pp = pot_particles(rd, seed)
    mass = pp.particle_density * 4.0 / 3.0 * math.pi * pp.radius**3
    centre = mass @ pp.position / mass.sum()
    phase = cond.phase_ms * 1e-3
    verts, _ = part.at(phase)
    mesh = trimesh.Trimesh(verts, part.faces, process=False)
    d = direction(cond)
    target = part.aim + np.array([cond.offset_mm[0], cond.offset_mm[1], 0.0]) * 1e-3
    try:
        pl = place(mesh, pp.position, pp.radius, centre, target, d, rd.start_gap)
    except (MissError, ValueError) as err:
        raise ImpactError(f"{cond.label()}: {err}") from None
    g = sim.gravity_m_s2
    s = pl.travel_to_touch
    if cond.velocity_m_s is None:
        v_touch = math.sqrt(2.0 * g * rd.height)
        v_start = math.sqrt(max(v_touch**2 - 2.0 * g * s, 0.0))
        touch_time = (v_touch - v_start) / g
        start_velocity = v_start * d
        impact_velocity = v_touch * d
    else:
        impact_velocity = np.asarray(cond.velocity_m_s, dtype=float)
        touch_time = s / float(np.linalg.norm(impact_velocity))
        start_velocity = impact_velocity - np.array([0.0, 0.0, -g]) * touch_time
    position = pp.position + pl.shift
    velocity = np.tile(start_velocity, (len(position), 1))
    return PreparedCondition(
        cond,
        rd,
        part,
        position,
        velocity,
        pp.radius,
        pp.body_position,
        pp.bond_pairs,
        pp.particle_density,
        pp.pot_mass,
        touch_time,
        impact_velocity,
        seed,
    )


def build_scene(pc: PreparedCondition):
    """The engine scene: the pot's spheres and bonds and the part as the mesh wall ``PART_WALL``."""
    b, part_id = pot_scene(
        pc.drop, pc.position, pc.velocity, pc.radius, pc.bond_pairs, pc.particle_density, "part"
    )
    motion = None
    if pc.part.motion is not None:
        motion = PhasedMotion(pc.part.motion, pc.condition.phase_ms * 1e-3, pc.touch_time)
    vertices = pc.part.at(pc.condition.phase_ms * 1e-3 - pc.touch_time)[0]
    b.add_mesh_wall(PART_WALL, part_id, vertices, pc.part.faces, motion=motion)
    return b, motion


class _TriangleGeometry:
    """t -> (unit normals, areas) of the part's triangles at simulation time t."""

    def __init__(self, part: PartGeometry, motion):
        self.part, self.motion = part, motion
        self.static = triangle_geometry(part.vertices, part.faces) if motion is None else None

    def __call__(self, t: float):
        if self.static is not None:
            return self.static
        return triangle_geometry(self.motion(t)[0], self.part.faces)


def run_condition(
    pc: PreparedCondition,
    out: Path | None = None,
    rrd: Path | None = None,
    spec_json: dict | None = None,
    progress=None,
    card_sample: dict | None = None,
) -> tuple[dict, dict]:
    """Simulate and measure one prepared condition; returns (summary dict, per-output arrays).

    ``out`` (.h5): the engine result with per-triangle impulses plus the ``impact`` group (forces,
    pressures, maps, damage) and the summary; ``rrd``: a Rerun recording with the part coloured by
    contact pressure. ``card_sample``: the pot card's place in its calibration's solution set
    (:meth:`workbench.impact.samples.CardSample.record`): added to the summary and, as root attributes
    ``card_sample``, ``card_sample_k``, ``card_samples``, ``pot_card_hash`` and ``card_values`` (JSON),
    to the result file.
    """
    from workbench.engine import Simulation

    start = _time.perf_counter()
    builder, motion = build_scene(pc)
    model = finalize_model(pc.drop, builder)
    sim = Simulation(model)
    record = ImpactRecord(
        PART_WALL, model.particle_mass, _TriangleGeometry(pc.part, motion), body_position=pc.body_position
    )
    observers: list = [record]
    writer = recorder = None
    try:
        if out is not None:
            from workbench.results import ResultWriter

            writer = ResultWriter(
                out,
                model,
                spec_json=json.dumps(spec_json or {}, sort_keys=True),
                cards_json=json.dumps({"pot": pc.drop.pot.to_dict(), "part": pc.drop.plate.to_dict()}),
                extra_attrs={
                    "study": "impact",
                    "workbench_version": __version__,
                    **_card_sample_attrs(card_sample),
                },
                triangle_impulse=True,
                compact=True,  # the particle series to the scene's stated precision, as drop files
            )
            observers.append(writer)
        if rrd is not None:
            from workbench.impact.record import part_recorder

            recorder = part_recorder(rrd, pc, model)
            observers.append(recorder)
        sim.run(
            simulated_duration(pc),
            pc.drop.output_interval,
            observers=observers,
            progress=progress,
            keep_frames=False,
        )
        arrays = record.arrays()
        summary = summarize(pc, arrays, record, model, sim, _time.perf_counter() - start)
        if card_sample is not None:
            summary.update(card_sample)
        if writer is not None:
            _write_groups(writer, pc, arrays, summary)
            writer.close()
        if recorder is not None:
            from workbench.impact.record import record_pressure

            record_pressure(recorder, pc, arrays, summary)
            recorder.close()
    except BaseException:
        for obj in (writer, recorder):
            if obj is not None:
                obj.abort()
        raise
    return summary, arrays


def _card_sample_attrs(card_sample: dict | None) -> dict:
    """HDF5 root attributes of a card sample (values as a JSON string)."""
    if card_sample is None:
        return {}
    return {k: json.dumps(v, sort_keys=True) if isinstance(v, dict) else v for k, v in card_sample.items()}


def summarize(
    pc: PreparedCondition, arrays: dict, record: ImpactRecord, model, sim, wall_time: float
) -> dict:
    """The condition's summary: its settings, the metrics and the pot damage (JSON-able)."""
    c = pc.condition
    intact = record.final_bond_intact if record.final_bond_intact is not None else np.ones(0, bool)
    pot_height = pc.drop.shape[2]
    summary = {
        "part": c.part,
        "drop_height_mm": c.height_mm,
        "impact_velocity_m_s": [float(x) for x in pc.impact_velocity],
        "impact_speed_m_s": float(np.linalg.norm(pc.impact_velocity)),
        "tilt_deg": c.tilt_deg,
        "offset_x_mm": c.offset_mm[0],
        "offset_y_mm": c.offset_mm[1],
        "phase_ms": c.phase_ms,
        "replicate": c.replicate,
        "seed": pc.seed,
        **impact_metrics(arrays),
        **motion_metrics(arrays, pc.drop.config.gravity_m_s2, pc.part.aim),
        **damage(np.asarray(model.bond_pairs), intact, pc.body_position, pot_height),
        "pot_card": pc.drop.pot.ref,
        "part_card": pc.drop.plate.ref,
        "particle_radius_m": pc.drop.particle_radius,
        "particle_count": int(len(pc.radius)),
        "pot_mass_kg": pc.pot_mass,
        "triangle_count": int(len(pc.part.faces)),
        "time_step_s": float(sim.time_step),
        "step_count": int(sim.step_count),
        "simulated_time_s": float(sim.time),
        "touch_time_s": pc.touch_time,
        "output_interval_s": pc.drop.output_interval,
        "device": pc.drop.config.device,
        "wall_time_s": wall_time,
    }
    return summary


def _write_groups(writer, pc: PreparedCondition, arrays: dict, summary: dict) -> None:
    maps = triangle_maps(arrays)
    writer.add_group(
        "impact",
        {
            "triangle_pressure": arrays["triangle_pressure"].astype(np.float32),
            "wall_mean_force": arrays["wall_mean_force"],
            "wall_peak_force": arrays["wall_peak_force"],
            "com_position": arrays["com_position"],
            "com_velocity": arrays["com_velocity"],
            "pot_axis": arrays["pot_axis"],
            "bonds_intact": arrays["bonds_intact"],
            "faces": pc.part.faces,
            "rest_vertices": pc.part.vertices,
            "triangle_area": arrays["triangle_area"][0],
            "body_position": pc.body_position,
            "maps": {
                "peak_force": maps["peak_force"],
                "peak_pressure": maps["peak_pressure"],
                "impulse": maps["impulse"],
            },
        },
        {
            "units": "triangle_pressure Pa (float32; mean over the output interval ending at the "
            "output; the triangle forces are /walls/part/triangle_impulse over the interval), "
            "wall_mean_force N, wall_peak_force N (max |F| over the interval's steps), com_position m, "
            "com_velocity m/s, pot_axis (unit vector: the pot frame's +z in the world), rest_vertices m, "
            "triangle_area m^2, body_position m (pot frame), "
            "maps: peak_force N, peak_pressure Pa, impulse N s",
            "wall": PART_WALL,
            "part": pc.condition.part,
        },
    )
    writer.add_group("summary", {}, {"json": json.dumps(summary, sort_keys=True)})
