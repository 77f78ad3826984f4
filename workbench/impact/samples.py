"""Card samples: the pot's calibration uncertainty carried into an impact study.

A calibration answers with a distribution of settings, not one point. The card's evidence holds either
a posterior sample, ``calibration.extra["posterior"]["samples"]`` (a Bayesian calibration), or a sample
of the equally good settings, ``calibration.extra["solution_set"]`` (docs/interfaces.md, impact study).
:func:`sample_cards` draws N settings from the posterior when the card has one, else from the solution
set (without replacement, ``numpy`` generator seeded with the study's ``pot.seed``) and derives one
card per setting: the same name, the next patch version (an unreleased version: the card is never
added to a library), the setting's values on every card path of each factor, the note "calibration
sample k of N". Each derived card has its own content hash; the study runs every condition on every one
of them and records which (index in the samples, hash, values) in the rows, the comparison and each
condition's HDF5 attributes.

A posterior sample is shaped as a solution set's entry, ``{"values": {factor: value}, ...}``, or is the
mapping ``{factor: value}`` itself. A factor is a name or a card path: a name is looked up in the
posterior's own ``paths`` (factor -> card paths, as the solution set's), then in the evidence's
factors (``name`` -> ``path`` and ``also``), then in the solution set's ``paths``; anything else must
be a card parameter path.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from materials import CardError, MaterialCard, load_card
from materials.versions import bump
from workbench.impact.spec import ImpactError

__all__ = ["CardSample", "Draws", "calibrated_card", "draws_of", "sample_cards", "solution_set_of"]

@dataclass(frozen=True)
class CardSample:
    """One drawn setting: ``index`` in the samples of its ``source`` (``"posterior"`` or
    ``"solution_set"``), ``k`` of ``of`` (1-based, in draw order), the factor ``values`` (SI, the card
    paths' units) and the derived ``card``."""

    index: int
    k: int
    of: int
    values: dict[str, float]
    predicted_N: float | None
    card: MaterialCard
    source: str = "solution_set"

    @property
    def content_hash(self) -> str:
        return self.card.content_hash

    def summary(self) -> dict[str, Any]:
        """The sample as the study's summary lists it: its place, the card's ref and hash, the values."""
        return {
            "index": self.index,
            "k": self.k,
            "of": self.of,
            "ref": self.card.ref,
            "content_hash": self.content_hash,
            "values": dict(self.values),
            "predicted_N": self.predicted_N,
            "source": self.source,
        }

    def record(self) -> dict[str, Any]:
        """What the results record of the sample (JSON-able), the keys a card sample adds to a row."""
        return {
            "card_sample": self.index,
            "card_sample_k": self.k,
            "card_samples": self.of,
            "pot_card_hash": self.content_hash,
            "card_values": dict(self.values),
        }


def _refuse(card: MaterialCard, why: str) -> ImpactError:
    return ImpactError(
        f"pot.card_samples (--card-samples): card {card.ref} {why}; calibrate it with workbench "
        "calibrate (e.g. `workbench calibrate --example paper --out DIR`, then pass --calibration DIR "
        "or name the calibrated card in pot.card)"
    )


NEITHER = (
    "has neither a posterior (calibration.extra.posterior) nor a solution set "
    "(calibration.extra.solution_set) in its calibration evidence"
)


def solution_set_of(card: MaterialCard) -> dict:
    """The card's checked solution set; ImpactError naming the card when it has none (or a broken one)."""
    if card.calibration is None:
        raise _refuse(card, "has no calibration evidence, so " + NEITHER.removeprefix("has "))
    sol = card.calibration.extra.get("solution_set")
    if not isinstance(sol, dict):
        raise _refuse(card, NEITHER)
    factors, paths, samples = sol.get("factors"), sol.get("paths"), sol.get("samples")
    if not isinstance(factors, list) or not factors or not isinstance(paths, dict):
        raise _refuse(card, "has a solution set without its factors and their card paths")
    for name in factors:
        if not isinstance(paths.get(name), list) or not paths[name]:
            raise _refuse(card, f"has a solution set whose factor {name!r} names no card path")
    if not isinstance(samples, list) or not samples:
        raise _refuse(card, "has a calibration solution set with no samples (no setting was predicted "
                      "within the tolerance)")
    for i, s in enumerate(samples):
        values = s.get("values") if isinstance(s, dict) else None
        if not isinstance(values, dict) or set(values) != set(factors) or not all(
            isinstance(values[n], int | float) and math.isfinite(values[n]) for n in factors
        ):
            raise _refuse(card, f"has a solution set whose samples[{i}] does not give a number for "
                          f"each of its factors {factors}")
    return sol


def draw(count: int, n: int, seed: int) -> list[int]:
    """``n`` distinct indices of ``range(count)``, the first ``n`` of a permutation seeded by ``seed``
    (so a larger N keeps the smaller N's samples)."""
    return [int(i) for i in np.random.default_rng(seed).permutation(count)[:n]]


@dataclass(frozen=True)
class Draws:
    """What card samples are drawn from: ``source`` (``"posterior"`` | ``"solution_set"``), the
    ``entries`` (each ``{"values": {factor: value}, "predicted_N": ...}``), the ``factors`` in order
    and each factor's card ``paths``; ``model``: how they were made (for the study's notes)."""

    source: str
    entries: list[dict]
    factors: list[str]
    paths: dict[str, list[str]]
    model: str


def _factor_paths(card: MaterialCard, posterior: dict) -> dict[str, list[str]]:
    """Factor name -> card paths known to the card's evidence (posterior, factors, solution set)."""
    known: dict[str, list[str]] = {}
    sol = card.calibration.extra.get("solution_set")
    if isinstance(sol, dict) and isinstance(sol.get("paths"), dict):
        known.update({k: list(v) for k, v in sol["paths"].items() if isinstance(v, list) and v})
    for f in card.calibration.factors:
        d = f.model_dump()
        if d.get("name"):
            also = d.get("also") or []
            known[d["name"]] = [d["path"], *(also if isinstance(also, list | tuple) else [also])]
    if isinstance(posterior.get("paths"), dict):
        known.update({k: list(v) for k, v in posterior["paths"].items() if isinstance(v, list) and v})
    return known


def _posterior(card: MaterialCard, posterior) -> Draws:
    where = "calibration.extra.posterior"
    if not isinstance(posterior, dict) or not isinstance(posterior.get("samples"), list):
        raise _refuse(card, f"has a {where} without a list of samples ({where}.samples)")
    samples = posterior["samples"]
    if not samples:
        raise _refuse(card, f"has an empty {where}.samples")
    known = _factor_paths(card, posterior)
    entries, factors = [], None
    for i, s in enumerate(samples):
        values = s.get("values") if isinstance(s, dict) and isinstance(s.get("values"), dict) else s
        if not isinstance(values, dict) or not values or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in values.values()
        ):
            raise _refuse(card, f"has a {where}.samples[{i}] that is not a mapping of factor names or card "
                          "paths to numbers (or {\"values\": that mapping})")
        if factors is None:
            factors = list(values)
        elif set(values) != set(factors):
            raise _refuse(card, f"has a {where}.samples[{i}] with factors {sorted(values)}, not those of "
                          f"samples[0] {sorted(factors)}")
        predicted = s.get("predicted_N") if isinstance(s.get("values"), dict) else None
        entries.append({"values": {k: float(values[k]) for k in factors}, "predicted_N": predicted})
    paths = {}
    for name in factors:
        if name in known:
            paths[name] = known[name]
            continue
        try:
            card.get(name)
        except (KeyError, ValueError, TypeError, AttributeError, CardError):
            raise _refuse(card, f"has a {where}.samples entry {name!r} that is neither a calibrated factor "
                          f"({', '.join(sorted(known)) or 'none named'}) nor a card parameter path") from None
        paths[name] = [name]
    how = posterior.get("method") or posterior.get("note") or "posterior"
    return Draws("posterior", entries, factors, paths, str(how))


def draws_of(card: MaterialCard) -> Draws:
    """The settings card samples are drawn from: the posterior when the card's evidence has one, else
    its solution set (:func:`solution_set_of`); ImpactError naming both fields when it has neither."""
    if card.calibration is not None and "posterior" in card.calibration.extra:
        return _posterior(card, card.calibration.extra["posterior"])
    sol = solution_set_of(card)
    entries = [{"values": s["values"], "predicted_N": s.get("predicted_N")} for s in sol["samples"]]
    return Draws("solution_set", entries, list(sol["factors"]), sol["paths"], str(sol.get("model", "?")))


def sample_cards(card: MaterialCard, n: int, seed: int) -> list[CardSample]:
    """``n`` derived cards drawn from ``card``'s posterior or solution set (the module docstring)."""
    if n < 2:
        raise ImpactError(f"pot.card_samples (--card-samples): {n} card samples; allowed: 2 or more")
    src = draws_of(card)
    samples = src.entries
    where = "posterior" if src.source == "posterior" else "solution set"
    if n > len(samples):
        raise ImpactError(
            f"pot.card_samples (--card-samples): {n} card samples, but card {card.ref}'s {where} "
            f"holds {len(samples)}; allowed: 2 to {len(samples)}"
        )
    version = bump(card.version, "patch")
    date = card.provenance.date or (card.derivation.date if card.derivation is not None else None)
    out = []
    for k, index in enumerate(draw(len(samples), n, seed), start=1):
        values = {name: float(samples[index]["values"][name]) for name in src.factors}
        changes = {path: values[name] for name in src.factors for path in src.paths[name]}
        note = (
            f"calibration sample {k} of {n}: entry {index} of {card.ref}'s {where} "
            "(unreleased, for an impact study)"
        )
        try:
            derived = card.derive(
                changes,
                version=version,
                note=note,
                source="calibrated",
                produced_by="workbench impact --card-samples",
                date=date,
            )
        except CardError as err:
            raise _refuse(card, f"has a {where} that does not apply to it ({err})") from None
        predicted = samples[index].get("predicted_N")
        out.append(CardSample(index, k, n, values, predicted, derived, src.source))
    return out


def calibrated_card(path: str | Path) -> MaterialCard:
    """The card a calibration produced: ``path`` is a card file (JSON) or a ``workbench calibrate``
    output folder (its ``summary.json`` names the card it wrote; the file is looked for where the
    summary says, then in the folder's ``library``). ImpactError naming ``--calibration`` otherwise."""
    path = Path(path)
    if path.is_file():
        try:
            return load_card(path)
        except CardError as err:
            raise ImpactError(f"--calibration: {path} is not a card file: {err}") from None
    if not path.is_dir():
        raise ImpactError(f"--calibration: {path} is neither a card file nor a calibration output folder")
    summary_file = path / "summary.json"
    try:
        summary = json.loads(summary_file.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ImpactError(
            f"--calibration: {path} holds no readable summary.json of a workbench calibrate run ({err})"
        ) from None
    written = summary.get("card") if isinstance(summary, dict) else None
    if not written:
        why = summary.get("message") or f"stopped after {summary.get('stopped_after')}"
        raise ImpactError(f"--calibration: the calibration in {path} wrote no card ({why})")
    ref = written.get("ref", "")
    candidates = [Path(written.get("path", "")), path / "library" / f"{ref}.json"]
    for file in candidates:
        if file.is_file():
            try:
                card = load_card(file)
            except CardError as err:
                raise ImpactError(f"--calibration: {file}: {err}") from None
            if card.ref == ref and card.content_hash == written.get("content_hash"):
                return card
    raise ImpactError(
        f"--calibration: the card {ref} that the calibration in {path} wrote (hash "
        f"{written.get('content_hash')}) is not at {candidates[0]} nor in {path / 'library'}"
    )
