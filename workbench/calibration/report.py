"""A self-contained HTML report: figures as PNG, tables as CSV files next to ``index.html``.

Public API (stable):

``Section(title, text="", tables={}, figures={})``: ``text`` is plain text (escaped; blank lines
separate paragraphs), ``tables`` maps a name to a pandas DataFrame (written as ``<name>.csv`` and shown
as an HTML table), ``figures`` maps a name to a matplotlib Figure (written as ``<name>.png`` with the
Agg renderer). A section may also be a plain dict with those keys.

``write_report(out_dir, sections, title="Calibration report") -> Path`` (the path of index.html).
Everything is rendered into a temporary folder inside ``out_dir`` first; then every file is moved into
``out_dir`` with ``os.replace`` (atomic per file), ``index.html`` last, so an index never points at a
missing or half-written file. Other files already in ``out_dir`` are left alone; an asset of the same
name is replaced. File names must be unique across sections and are reduced to [A-Za-z0-9_.-].
"""

from __future__ import annotations

import html
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")

_STYLE = """
body { font-family: sans-serif; max-width: 70em; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.6em; text-align: right; }
th { background: #eee; } img { max-width: 100%; } .csv { font-size: 0.8em; }
"""


@dataclass
class Section:
    title: str
    text: str = ""
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)


def _safe_name(name: str) -> str:
    cleaned = _SAFE.sub("_", str(name)).strip("._")
    if not cleaned:
        raise ValueError(f"file name {name!r} has no usable characters")
    return cleaned


def _as_section(section) -> Section:
    if isinstance(section, Section):
        return section
    if isinstance(section, dict):
        unknown = set(section) - {"title", "text", "tables", "figures"}
        if unknown or "title" not in section:
            raise ValueError(
                f"a report section needs 'title' and may have text, tables, figures; got {sorted(section)}"
            )
        return Section(**section)
    raise TypeError(f"a report section must be a Section or a dict, got {type(section).__name__}")


def _paragraphs(text: str) -> str:
    blocks = [b.strip() for b in text.split("\n\n") if b.strip()]
    return "".join(f"<p>{html.escape(b).replace(chr(10), '<br>')}</p>\n" for b in blocks)


def write_report(out_dir, sections, title: str = "Calibration report") -> Path:
    """Write index.html with its PNG figures and CSV tables into ``out_dir``; returns index.html's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sections = [_as_section(s) for s in sections]
    used: set[str] = set()

    def claim(name: str, suffix: str) -> str:
        fname = _safe_name(name) + suffix
        if fname in used or fname == "index.html":
            raise ValueError(f"report file name {fname!r} is used twice")
        used.add(fname)
        return fname

    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        body = [f"<h1>{html.escape(title)}</h1>\n"]
        for sec in sections:
            body.append(f"<h2>{html.escape(sec.title)}</h2>\n{_paragraphs(sec.text)}")
            for name, frame in sec.tables.items():
                fname = claim(name, ".csv")
                frame.to_csv(tmp / fname)
                body.append(f"<h3>{html.escape(str(name))}</h3>\n")
                body.append(frame.to_html(float_format=lambda v: f"{v:.6g}", na_rep="n/a", escape=True))
                body.append(f'<p class="csv"><a href="{fname}">{fname}</a></p>\n')
            for name, fig in sec.figures.items():
                fname = claim(name, ".png")
                fig.savefig(tmp / fname, dpi=110)
                body.append(f'<figure><img src="{fname}" alt="{html.escape(str(name))}"></figure>\n')
        page = (
            f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{_STYLE}</style></head>\n<body>\n{''.join(body)}</body></html>\n"
        )
        (tmp / "index.html").write_text(page, encoding="utf-8")
        for fname in sorted(used):
            os.replace(tmp / fname, out / fname)
        os.replace(tmp / "index.html", out / "index.html")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out / "index.html"


def screening_sections(result, prefix: str = "screening") -> list[Section]:
    """Report sections of an ``analysis.ScreeningResult``: effects table, design check, Pareto chart."""
    check = result.design_check
    verdict = "balanced and orthogonal" if check.balanced and check.orthogonal else "NOT balanced/orthogonal"
    text = [
        f"{result.n_runs} runs, {len(result.names)} factors, residual df {result.residual_df}, "
        f"R^2 {result.r2:.4f}. Design check: {verdict}."
    ]
    text += [f"Design issue: {issue}" for issue in check.issues]
    text += list(result.notes)
    if result.curvature:
        text.append(
            f"Curvature (centre runs): SS {result.curvature['sum_sq']:.4g}, p {result.curvature['p']:.4g}"
        )
    return [
        Section(
            title="Screening",
            text="\n\n".join(text),
            tables={f"{prefix}_effects": result.effects},
            figures={f"{prefix}_pareto": result.pareto_figure()},
        )
    ]


def rsm_sections(result, optimum=None, prefix: str = "rsm") -> list[Section]:
    """Report sections of an ``analysis.RSMResult`` (and an optional ``optimize.Optimum``)."""
    fit = pd.DataFrame(
        {
            "value": {
                "R^2": result.r2,
                "adjusted R^2": result.adj_r2,
                "predicted R^2": result.pred_r2,
                "adequate precision": result.adeq_precision,
                "C.V. %": result.cv_pct,
                "std. dev.": result.std_dev,
                "mean": result.mean,
                "PRESS": result.press,
            }
        }
    )
    coef = pd.DataFrame({"coefficient": result.coefficients, "std_error": result.std_errors})
    figures = {
        f"{prefix}_predicted_vs_actual": result.predicted_vs_actual_figure(),
        f"{prefix}_residuals": result.residual_figure(),
    }
    for (i, j), fig in zip(_pairs(result.names), result.surface_figures(), strict=True):
        figures[f"{prefix}_surface_{i}_{j}"] = fig
    sections = [
        Section(
            title="Response surface (full quadratic, coded units)",
            text="\n\n".join(
                [
                    "In coded factors: " + result.equation(),
                    *(["In actual factors: " + result.equation(actual=True)] if result.ranges else []),
                    *result.notes,
                ]
            ),
            tables={
                f"{prefix}_coefficients": coef,
                f"{prefix}_anova": result.anova,
                f"{prefix}_fit": fit,
                f"{prefix}_diagnostics": result.diagnostics,
            },
            figures=figures,
        )
    ]
    if optimum is not None:
        sections += optimum_sections(result, optimum, prefix)
    return sections


def optimum_sections(result, optimum, prefix: str = "rsm") -> list[Section]:
    """Report section of an ``optimize.Optimum`` found on the ``analysis.RSMResult`` ``result``."""
    from workbench.calibration.optimize import solutions_figure

    point = pd.DataFrame({"coded": optimum.coded, **({"real": optimum.real} if optimum.real else {})})
    sol = optimum.solutions
    text = [
        f"Target {optimum.target:g} +- {optimum.tolerance:g}: predicted {optimum.predicted:.4g}, "
        f"desirability {optimum.desirability:.4f}, {100 * (1 - optimum.alpha):g} % prediction "
        f"interval [{optimum.prediction_interval[0]:.4g}, {optimum.prediction_interval[1]:.4g}].",
        f"{sol.count} of {sol.grid_points} grid points ({100 * sol.fraction:.2f} % of the box) "
        f"predict within the tolerance: the optimum is not unique.",
        *optimum.notes,
    ]
    extent = pd.DataFrame(
        {
            f"coded {b}": {n: (v[i] if v else float("nan")) for n, v in sol.extent_coded.items()}
            for i, b in enumerate(("min", "max"))
        }
    )
    return [
        Section(
            title="Optimisation to the target (desirability)",
            text="\n\n".join(text),
            tables={f"{prefix}_optimum": point, f"{prefix}_solutions_extent": extent},
            figures={f"{prefix}_solutions": solutions_figure(result, optimum)},
        )
    ]


def _pairs(names):
    return [(a, b) for k, a in enumerate(names) for b in names[k + 1 :]]
