"""The calibration's input error (a leaf module: every calibration module may import it)."""

from __future__ import annotations


class PlanError(ValueError):
    """A calibration plan was refused. ``problems`` lists ``(field, message)`` pairs."""

    def __init__(self, problems: list[tuple[str, str]] | str, source: str | None = None):
        if isinstance(problems, str):
            problems = [("", problems)]
        self.problems = list(problems)
        head = f"{source}: " if source else ""
        lines = [f"{f}: {m}" if f else m for f, m in self.problems]
        text = head + (lines[0] if len(lines) == 1 else f"{len(lines)} problems\n  " + "\n  ".join(lines))
        super().__init__(text)
