"""The calibration stages, one module each, and the table the runner and the plan read.

To add a stage: a module here with a :class:`~workbench.calibration.stages.base.Stage` subclass (its
``name``, its settings ``Config``, ``run``), and one entry in :data:`STAGES` at the place in the
order where it runs. The plan then accepts ``[stages.<name>]``, ``workbench calibrate --stage``
offers it, and the runner runs it, on the routes its ``routes`` (``Stage.on_route``) name: the
plan's ``method``, ``"doe"`` (bracket, screening, path, rsm, optimise, verify, refine) or
``"surrogate"`` (bracket, optionally screening, surrogate) or
``"bayes"`` (bayes). See docs/interfaces.md (calibration runner).
"""

from __future__ import annotations

from workbench.calibration.stages.base import (
    Context,
    Handovers,
    Stage,
    StageConfig,
    StageResult,
)
from workbench.calibration.stages.bayes import Bayes
from workbench.calibration.stages.bracket import Bracket
from workbench.calibration.stages.optimise import Optimise
from workbench.calibration.stages.path import TargetPath
from workbench.calibration.stages.refine import Refine
from workbench.calibration.stages.rsm import ResponseSurface
from workbench.calibration.stages.screening import Screening
from workbench.calibration.stages.surrogate import Surrogate
from workbench.calibration.stages.verify import Verify

__all__ = ["STAGES", "Context", "Handovers", "Stage", "StageConfig", "StageResult"]

#: every stage, by name, in the order a calibration runs them
STAGES: dict[str, type[Stage]] = {
    cls.name: cls
    for cls in (Bracket, Screening, Surrogate, Bayes, TargetPath, ResponseSurface, Optimise, Verify, Refine)
}
