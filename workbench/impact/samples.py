"""Card samples: the pot's calibration uncertainty carried into an impact study.

A calibration answers with a set of equally good settings, not one point: the card's evidence holds a
sample of them, ``calibration.extra["solution_set"]`` (docs/interfaces.md, impact study).
:func:`sample_cards` draws N of those settings (without replacement, ``numpy`` generator seeded with
the study's ``pot.seed``) and derives one card per setting: the same name, the next patch version (an
unreleased version: the card is never added to a library), the setting's values on every card path of
each factor, the note "calibration sample k of N". Each derived card has its own content hash; the
study runs every condition on every one of them and records which (index in the solution set, hash,
values) in the rows, the comparison and each condition's HDF5 attributes.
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

__all__ = ["CardSample", "calibrated_card", "sample_cards", "solution_set_of"]

@dataclass(frozen=True)
class CardSample:
    """One drawn setting: ``index`` in the solution set's ``samples``, ``k`` of ``of`` (1-based, in
    draw order), the factor ``values`` (SI, the card paths' units) and the derived ``card``."""

    index: int
    k: int
    of: int
    values: dict[str, float]
    predicted_N: float | None
    card: MaterialCard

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


def solution_set_of(card: MaterialCard) -> dict:
    """The card's checked solution set; ImpactError naming the card when it has none (or a broken one)."""
    if card.calibration is None:
        raise _refuse(card, "has no calibration evidence, so no calibration solution set")
    sol = card.calibration.extra.get("solution_set")
    if not isinstance(sol, dict):
        raise _refuse(card, "has no calibration solution set in its evidence")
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


def sample_cards(card: MaterialCard, n: int, seed: int) -> list[CardSample]:
    """``n`` derived cards drawn from ``card``'s solution set (see the module docstring)."""
    if n < 2:
        raise ImpactError(f"pot.card_samples (--card-samples): {n} card samples; allowed: 2 or more")
    sol = solution_set_of(card)
    samples = sol["samples"]
    if n > len(samples):
        raise ImpactError(
            f"pot.card_samples (--card-samples): {n} card samples, but card {card.ref}'s solution set "
            f"holds {len(samples)}; allowed: 2 to {len(samples)}"
        )
    version = bump(card.version, "patch")
    date = card.provenance.date or (card.derivation.date if card.derivation is not None else None)
    out = []
    for k, index in enumerate(draw(len(samples), n, seed), start=1):
        values = {name: float(samples[index]["values"][name]) for name in sol["factors"]}
        changes = {path: values[name] for name in sol["factors"] for path in sol["paths"][name]}
        note = (
            f"calibration sample {k} of {n}: entry {index} of {card.ref}'s solution set "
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
            raise _refuse(card, f"has a solution set that does not apply to it ({err})") from None
        predicted = samples[index].get("predicted_N")
        out.append(CardSample(index, k, n, values, predicted, derived))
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
