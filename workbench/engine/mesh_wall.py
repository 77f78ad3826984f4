"""Device data of one triangle-mesh wall: vertices, velocities, Warp mesh, contact histories, impulses."""

from __future__ import annotations

import numpy as np
import warp as wp

from kernels import walls as kw

__all__ = ["MeshWall"]


class MeshWall:
    """Device data of one triangle-mesh wall (``wall``: a ``Model`` wall of kind "mesh", ``n`` spheres).

    The contact history is double-buffered (``count``, ``normal``, ``history`` [2]; ``parity`` picks
    the one read this step); ``move(t)`` places a moving wall by its ``motion(t)``.
    """

    def __init__(self, wid, wall, n, device):
        self.wid = wid
        self.name = wall.name
        self.material = wall.material
        self.motion = wall.motion
        self.faces_np = wall.faces
        verts = np.asarray(wall.vertices, dtype=float)
        vel = np.zeros_like(verts)
        if self.motion is not None:
            verts, vel = self._call_motion(0.0, verts.shape)
        self.vertices = wp.array(verts, dtype=wp.vec3d, device=device)
        self.vertex_velocity = wp.array(vel, dtype=wp.vec3d, device=device)
        self.points = wp.array(verts.astype(np.float32), dtype=wp.vec3, device=device)
        self.faces = wp.array(wall.faces.reshape(-1), dtype=wp.int32, device=device)
        self.mesh = wp.Mesh(points=self.points, indices=self.faces)
        self.shape = verts.shape
        slots = kw.HISTORY_SLOTS
        self.count = [wp.zeros(n, dtype=wp.int32, device=device) for _ in range(2)]
        self.normal = [wp.zeros(n * slots, dtype=wp.vec3d, device=device) for _ in range(2)]
        self.history = [wp.zeros(n * slots, dtype=wp.vec3d, device=device) for _ in range(2)]
        self.triangle_impulse = wp.zeros(len(wall.faces), dtype=wp.vec3d, device=device)
        self.parity = 0
        self.initial_vertices = verts

    def _call_motion(self, t, shape):
        verts, vel = self.motion(t)
        verts = np.asarray(verts, dtype=np.float64)
        vel = np.asarray(vel, dtype=np.float64)
        if verts.shape != shape or vel.shape != shape:
            raise ValueError(
                f"wall {self.name!r} motion({t}) must return two arrays of shape {shape}, got "
                f"{verts.shape} and {vel.shape}"
            )
        return verts, vel

    def move(self, t):
        verts, vel = self._call_motion(t, self.shape)
        self.vertices.assign(verts)
        self.vertex_velocity.assign(vel)
        self.points.assign(verts.astype(np.float32))
        self.mesh.refit()
