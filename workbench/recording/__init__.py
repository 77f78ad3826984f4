"""Rerun recordings of simulations (``.rrd`` files, opened with ``rerun FILE.rrd``).

```python
from workbench.recording import RerunRecorder, default_blueprint, output_count
rec = RerunRecorder("drop.rrd", particle_radius=model.particle_radius, bond_pairs=model.bond_pairs,
                    blueprint=default_blueprint(),
                    output_count=output_count(duration, output_interval))  # stride from the budget
rec.log_mesh("world/walls/plate", vertices, faces)          # static geometry
sim.run(duration, output_interval, observers=[rec])          # wall forces per output, particles on rec.every
rec.log_series("force/tekscan", times, forces)               # curves computed after the run
rec.log_images("sensor/pressure", times, maps, vmax=0.179e6) # colour-mapped 2-D maps
rec.close()                                                  # atomic: the file appears only now
```
"""

from workbench.recording.rerun_recorder import (
    PARTICLE_BUDGET_BYTES,
    RerunRecorder,
    default_blueprint,
    entity_paths,
    frame_bytes,
    output_count,
    particle_stride,
)

__all__ = [
    "PARTICLE_BUDGET_BYTES",
    "RerunRecorder",
    "default_blueprint",
    "entity_paths",
    "frame_bytes",
    "output_count",
    "particle_stride",
]
