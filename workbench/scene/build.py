"""Turn a validated scene spec into an engine model (`SceneBuilder` -> `finalize`) and its provenance."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench import __version__
from workbench.scene.errors import SpecError
from workbench.scene.resolve import ResolvedScene, resolve_scene
from workbench.scene.spec import SceneSpec


@dataclass
class Provenance:
    """What a result must carry to say how it was made.

    spec: the spec as validated (defaults filled in, file paths absolute) plus `resolved` (the materials,
    interactions and bodies it resolved to). cards: every material card used, with its content hash.
    particle_groups: global particle index ranges [start, stop) of the loose spheres and of each body.
    """

    spec: dict[str, Any]
    cards: list[dict[str, Any]]
    package_version: str
    particle_groups: dict[str, Any]
    notes: list[str] = field(default_factory=list)

    def spec_json(self) -> str:
        return json.dumps(self.spec, sort_keys=True)

    def cards_json(self) -> str:
        return json.dumps(self.cards, sort_keys=True)

    def card_hashes(self) -> dict[str, str]:
        """'name@version' -> content hash of every card used."""
        return {f"{c['name']}@{c['version']}": c["content_hash"] for c in self.cards}

    def extra_attrs(self) -> dict[str, Any]:
        """Root attributes for `ResultWriter` beyond spec, cards and package version."""
        return {
            "particle_groups": self.particle_groups,
            "card_hashes": self.card_hashes(),
            "notes": self.notes,
        }


def engine_options(spec: SceneSpec):
    """`EngineOptions` from the spec's simulation section."""
    from workbench.engine import EngineOptions

    sim = spec.simulation
    return EngineOptions(
        time_step=sim.time_step,
        rayleigh_fraction=sim.rayleigh_fraction,
        damping=sim.damping,
        rolling=sim.rolling,
    )


def _body_material(scene: ResolvedScene, body: Any) -> str:
    """The engine-material key of a body: its material's name, or 'material:body' when the body's
    particle density differs from the material's (density scaled to the bulk mass)."""
    if body.particle_density == scene.materials[body.material].density:
        return body.material
    return f"{body.material}:{body.name}"


def _add_materials(b: Any, scene: ResolvedScene) -> dict[str, int]:
    """Engine materials: one per spec material, plus one per body whose particle density differs from the
    material's (density scaled to the bulk mass). Returns engine-material key -> id."""
    ids: dict[str, int] = {}
    for name, m in scene.materials.items():
        ids[name] = b.add_material(
            name, density=m.density, poisson_ratio=m.poisson_ratio, shear_modulus=m.shear_modulus
        )
    for body in scene.bodies:
        m = scene.materials[body.material]
        key = _body_material(scene, body)
        if key not in ids:
            ids[key] = b.add_material(
                key,
                density=body.particle_density,
                poisson_ratio=m.poisson_ratio,
                shear_modulus=m.shear_modulus,
            )
    return ids


def _base(key: str) -> str:
    return key.split(":", 1)[0]


def _add_interactions(b: Any, scene: ResolvedScene, ids: dict[str, int]) -> None:
    keys = list(ids)
    for i, a in enumerate(keys):
        for c in keys[i:]:
            pair = tuple(sorted((_base(a), _base(c))))
            inter = scene.interactions.get(pair)
            if inter is not None:
                b.set_interaction(
                    ids[a],
                    ids[c],
                    restitution=inter.restitution,
                    static_friction=inter.static_friction,
                    rolling_friction=inter.rolling_friction,
                )


def _add_spheres(b: Any, spec: SceneSpec, ids: dict[str, int]) -> np.ndarray:
    """Loose spheres in spec order, one `add_spheres` per run of one material, so global id k is
    spheres[k]. Returns the global ids (n,)."""
    spheres = spec.spheres
    n = len(spheres)
    cuts = (np.flatnonzero(np.diff(spheres.material_index)) + 1).tolist()
    global_ids = np.zeros(n, np.int64)
    for start, stop in zip([0, *cuts], [*cuts, n], strict=True):
        if start == stop:
            continue
        idx = b.add_spheres(
            spheres.position[start:stop],
            spheres.radius[start:stop],
            material=ids[spheres.material(start)],
            velocity=spheres.velocity[start:stop],
            angular_velocity=spheres.angular_velocity[start:stop],
            kinematic=spheres.kinematic[start:stop],
            force=spheres.force[start:stop],
        )
        global_ids[start:stop] = np.arange(idx.start, idx.stop) if isinstance(idx, slice) else np.asarray(idx)
    return global_ids


def _add_sphere_bonds(b: Any, spec: SceneSpec, sphere_ids: np.ndarray) -> None:
    if len(spec.bonds):
        b.add_bonds(sphere_ids[spec.bonds.pairs], **spec.bonds.parameters())


#: the most steps a run may take: beyond 2^53, step x time step no longer counts every step exactly
MAX_STEPS = 2**53


def _check_steps(spec: SceneSpec, dt: float) -> None:
    """Refuse a time step that is not a finite number > 0 s, or a duration that takes more than
    MAX_STEPS steps of it, naming the field."""
    sim = spec.simulation
    field = "simulation.time_step" if sim.time_step is not None else "simulation.rayleigh_fraction"
    if not (math.isfinite(dt) and dt > 0.0):
        raise SpecError(
            [f"{field}: the time step is {dt!r} s; the materials and this value give no usable step"]
        )
    steps = sim.duration / dt
    if not steps <= MAX_STEPS:
        raise SpecError(
            [
                f"simulation.duration: {sim.duration:g} s takes {steps:.3g} steps of {dt:.3g} s, "
                f"more than the {MAX_STEPS:.3g} a run can count"
            ]
        )


def build_resolved(scene: ResolvedScene, device: str = "cpu", options: Any = None):
    """Build and finalize the engine model of a resolved scene. Returns (model, Provenance)."""
    from workbench.engine import SceneBuilder

    spec = scene.spec
    b = SceneBuilder(gravity=spec.simulation.gravity)
    ids = _add_materials(b, scene)
    _add_interactions(b, scene, ids)
    sphere_ids = _add_spheres(b, spec, ids)
    _add_sphere_bonds(b, spec, sphere_ids)
    groups: dict[str, Any] = {
        "spheres": [int(sphere_ids.min()), int(sphere_ids.max()) + 1] if len(sphere_ids) else [0, 0],
        "bodies": {},
    }
    for body in scene.bodies:
        key = _body_material(scene, body)
        n = len(body.radii)
        velocity, angular_velocity = body.particle_velocities()
        idx = b.add_spheres(
            body.positions,
            body.radii,
            material=ids[key],
            velocity=velocity,
            angular_velocity=angular_velocity,
        )
        start = idx.start if isinstance(idx, slice) else int(np.asarray(idx)[0])
        groups["bodies"][body.name] = [start, start + n]
        if body.bond is not None and len(body.bond_pairs):
            b.add_bonds(body.bond_pairs + start, **body.bond)
    for wall in scene.walls:
        if wall.kind == "plane":
            b.add_plane_wall(
                wall.name,
                ids[wall.material],
                point=tuple(wall.point),
                normal=tuple(wall.normal),
                velocity=tuple(wall.velocity),
            )
        else:
            b.add_mesh_wall(wall.name, ids[wall.material], wall.vertices, wall.faces, motion=wall.motion)
    model = b.finalize(device=device, options=options if options is not None else engine_options(spec))
    _check_steps(spec, float(model.time_step))
    resolved = spec.model_dump(mode="json")
    resolved["resolved"] = scene.summary()
    notes = list(scene.notes) + [
        f"bodies.{body.name}: {note}" for body in scene.bodies for note in body.notes
    ]
    return model, Provenance(resolved, scene.cards_json(), __version__, groups, notes)


def build_scene(spec: SceneSpec, device: str = "cpu", library: Any = None, options: Any = None):
    """Resolve `spec` (cards from `library`, default: built-in + user library) and build its engine model on
    `device`. Returns (model, Provenance). Raises `SpecError` for anything wrong in the spec or its files."""
    return build_resolved(resolve_scene(spec, library), device=device, options=options)
