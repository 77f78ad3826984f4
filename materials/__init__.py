"""Material cards: validated, versioned DEM parameters with provenance, and the library holding them.

    from materials import MaterialCard, Library, CardError
    card = Library().resolve("sunflower-pot-50@1.0.0")

Stored values are SI. See `materials.card` for the schema, `materials.library` for storage rules
and `materials.paths` for the parameter paths used by calibration.
"""

from materials.card import Bond, Interaction, MaterialCard, Measurement, ParticleModel, Shape, Target, pair
from materials.errors import CardError
from materials.evidence import CalibrationEvidence, Citation, Derivation, Provenance
from materials.library import Entry, Library, Problem, default_user_dir, load_card
from materials.quantities import Quantity

__all__ = [
    "Bond",
    "CalibrationEvidence",
    "CardError",
    "Citation",
    "Derivation",
    "Entry",
    "Interaction",
    "Library",
    "MaterialCard",
    "Measurement",
    "ParticleModel",
    "Problem",
    "Provenance",
    "Quantity",
    "Shape",
    "Target",
    "default_user_dir",
    "load_card",
    "pair",
]
