"""What is modelled: linear rotating structures and their builders (the bottom layer).

:class:`Structure` describes a linear structure as a function of rotor speed σ (mass,
stiffness K₀ + σ²K₁, damping, engine-order forcing, constrained coordinates with stops and
impact laws, names and units); :meth:`Structure.at` gives the :class:`LinearSystem` the
engine flies at one speed. Builders: :func:`paper_blade` (the paper's blade–absorber model,
from :class:`~tunedimpact.structures.parameters.Parameters` or a physical design) and
:func:`impact_oscillator` (the 1-DOF impact oscillator). :mod:`.parameters` holds the paper's
dimensionless model (M, K(σ), C(σ), the impact laws) and :mod:`.units` the physical designs
and design files. Nothing here imports from the layers above.
"""

from ._structure import EngineOrderForcing, Stops, Structure, TuningFamily
from .impact_oscillator import impact_oscillator
from .linear_system import Constraint, LinearSystem
from .paper_blade import paper_blade, paper_blade_tuning, paper_parameters

__all__ = [
    "EngineOrderForcing",
    "Constraint",
    "LinearSystem",
    "Stops",
    "Structure",
    "TuningFamily",
    "impact_oscillator",
    "paper_blade",
    "paper_blade_tuning",
    "paper_parameters",
]
