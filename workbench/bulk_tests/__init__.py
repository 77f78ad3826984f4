"""The paper's bulk tests of the pot besides the drop (section 2.2): the rebound test (restitution, eq. 5)
and the inclined-plane test (static friction, eq. 6), each onto a Q235 plate or a block of pot substrate.

```python
from workbench.bulk_tests import run_rebound, run_incline, InclineConfig
from workbench.drop import DropConfig
run_rebound(DropConfig(plate_card="q235-steel")).summary["restitution_coefficient"]
run_incline(InclineConfig(surface="q235-steel")).summary["friction_coefficient"]
```
"""

from workbench.bulk_tests.incline import InclineConfig, InclineError, run_incline
from workbench.bulk_tests.rebound import REBOUND, rebound_config, run_rebound
from workbench.bulk_tests.surface import surface_card

__all__ = [
    "REBOUND",
    "InclineConfig",
    "InclineError",
    "rebound_config",
    "run_incline",
    "run_rebound",
    "surface_card",
]
