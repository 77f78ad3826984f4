"""The Verlet neighbour list of a simulation and the criterion for rebuilding it.

Half list (partner j > i within r_i + r_j + skin), built on a Warp hash grid by
``kernels.neighbors.build_neighbor_list`` into one of two buffers (count (n,), partner ids and
tangential springs (n * capacity,)): a rebuild reads the current buffer and writes the other,
carrying the springs over. When to rebuild: ``kernels.neighbors``'s block criterion (the integration
kernels record each block's displacement range since the last build; see that module).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from kernels import neighbors as kn

__all__ = ["MAX_BLOCKS", "SPANS_RESET", "NeighborList"]

MAX_BLOCKS = 32768
SPANS_RESET = np.array([0.0] + [-np.inf] * 3 + [np.inf] * 3)


class NeighborList:
    """The neighbour list of the spheres at ``position`` (Warp vec3d array, m) of ``model``.

    ``count``, ``index``, ``history``: the current buffer; ``buffers[parity]`` both; ``capacity``
    partners per sphere. ``build_position``, ``block_of``, ``blk_lower``, ``blk_upper``: what the
    integration kernels update for the rebuild criterion. ``chunk``: spheres per thread.
    """

    def __init__(self, model, position, chunk: int, device):
        d = device
        n = model.particle_count
        self.model = model
        self.position = position
        self.device = d
        self.n = n
        self.chunk = chunk
        self._chunks = (n + chunk - 1) // chunk
        self.build_position = wp.zeros(n, dtype=wp.vec3d, device=d)
        # rebuild criterion (kernels.neighbors): per-block displacement ranges since the last build
        self.block_of = wp.zeros(n, dtype=wp.int32, device=d)
        self.blk_lower = wp.full(3 * MAX_BLOCKS, np.inf, dtype=wp.float64, device=d)
        self.blk_upper = wp.full(3 * MAX_BLOCKS, -np.inf, dtype=wp.float64, device=d)
        self._spans = wp.array(SPANS_RESET, dtype=wp.float64, device=d)
        self.block_factor = 1.5  # block width in cut-offs (2 R_max + skin); tuned on the pot drop
        self.radius_max = float(model.particle_radius.max())
        self.skin = model.neighbor_skin
        self.cell_factor = 1.0  # hash-grid cell width in units of the largest search radius
        self._alloc(16)
        self._max_count = wp.zeros(1, dtype=wp.int32, device=d)
        cpu = wp.get_device(d).is_cpu
        self._max_count_host = self._max_count.numpy() if cpu else None
        self.grid = wp.HashGrid(64, 64, 64, device=d, dtype=wp.float64)
        self.rebuild_count = 0
        # on the CPU the block ranges are read and reset through zero-copy views; on CUDA the seven
        # numbers of the verdict are copied each step
        self._spans_host = self._spans.numpy() if cpu else None
        self._blk_host = (self.blk_lower.numpy(), self.blk_upper.numpy()) if cpu else None

    def _alloc(self, cap):
        """Two neighbour buffers (count (n,), partner ids and springs (n * cap,)): a rebuild reads the
        current one and writes the other, carrying the tangential springs over."""
        d, n = self.device, self.n
        self.capacity = cap
        self.buffers = [
            (
                wp.zeros(n, dtype=wp.int32, device=d),
                wp.zeros(n * cap, dtype=wp.int32, device=d),
                wp.zeros(n * cap, dtype=wp.vec3d, device=d),
            )
            for _ in range(2)
        ]
        self.parity = 0

    @property
    def count(self):
        return self.buffers[self.parity][0]

    @property
    def index(self):
        return self.buffers[self.parity][1]

    @property
    def history(self):
        return self.buffers[self.parity][2]

    def _launch_build(self, src_cap, src, dst_cap, dst):
        m = self.model
        self._max_count.zero_()
        wp.launch(
            kn.build_neighbor_list,
            dim=self._chunks,
            device=self.device,
            inputs=[
                self.chunk,
                self.grid.id,
                self.position,
                m.d_radius,
                self.radius_max,
                self.skin,
                dst_cap,
                src_cap,
                *src,
                *dst,
                self._max_count,
            ],
        )
        return int(
            self._max_count_host[0] if self._max_count_host is not None else self._max_count.numpy()[0]
        )

    def rebuild(self) -> bool:
        """Rebuild the list (into the other buffer); grow the capacity when a sphere has more partners
        than fit. True when the buffers were reallocated (launches that use them must be recorded
        again)."""
        self.grid.build(points=self.position, radius=self.cell_factor * (2.0 * self.radius_max + self.skin))
        src = self.buffers[self.parity]
        cap = self.capacity
        needed = self._launch_build(cap, src, cap, self.buffers[1 - self.parity])
        grown = needed > cap
        if not grown:
            self.parity = 1 - self.parity
        else:
            old_cap = cap
            while cap < needed:
                cap *= 2
            self._alloc(cap)
            self._launch_build(old_cap, src, cap, self.buffers[0])
        wp.copy(self.build_position, self.position)
        self._assign_blocks()
        self.rebuild_count += 1
        return grown

    def needs_rebuild(self) -> bool:
        """The verdict of ``kernels.neighbors``'s block criterion for this step; resets the ranges."""
        self._cmd_spans.launch()
        nb3 = 3 * self._block_count
        if self._spans_host is not None:
            out = self._spans_host
            worst, glob = out[0], float(np.sum((out[1:4] - out[4:7]) ** 2))
            out[:] = SPANS_RESET
            self._blk_host[0][:nb3] = np.inf
            self._blk_host[1][:nb3] = -np.inf
        else:
            out = self._spans.numpy()
            worst, glob = out[0], float(np.sum((out[1:4] - out[4:7]) ** 2))
            self._spans.assign(SPANS_RESET)
            self.blk_lower[:nb3].fill_(np.inf)
            self.blk_upper[:nb3].fill_(-np.inf)
        far = self._block_width - 2.0 * self.radius_max
        return bool(worst >= self.skin**2 or glob >= far * far)  # False on NaN: the check reports it

    def _assign_blocks(self):
        """Cut space into blocks of ``block_factor`` cut-offs (at most MAX_BLOCKS) around the particles."""
        x = self.build_position.numpy()
        lo = x.min(axis=0)
        extent = x.max(axis=0) - lo
        width = self.block_factor * (2.0 * self.radius_max + self.skin)
        if not np.all(np.isfinite(extent)):
            extent = np.zeros(3)  # the stability check reports the non-finite state
        while True:
            dims = np.floor(extent / width).astype(np.int64) + 1
            if int(np.prod(dims)) <= MAX_BLOCKS:
                break
            width *= 1.26
        ijk = np.clip(np.floor((x - lo) / width).astype(np.int64), 0, dims - 1)
        self.block_of.assign(((ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]).astype(np.int32))
        self._block_width = float(width)
        self._block_count = int(np.prod(dims))
        self._cmd_spans = wp.launch(
            kn.block_spans,
            dim=self._block_count,
            device=self.device,
            record_cmd=True,
            inputs=[wp.vec3i(*(int(v) for v in dims)), self.blk_lower, self.blk_upper, self._spans],
        )
