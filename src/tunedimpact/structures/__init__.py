"""What is modelled: linear rotating structures and their builders (the bottom layer).

:class:`Structure` describes a linear structure as a function of rotor speed σ (mass,
stiffness K₀ + σ²K₁, damping, engine-order forcing, constrained coordinates with stops and
impact laws, names and units); :meth:`Structure.at` gives the :class:`LinearSystem` the
engine flies at one speed. Builders: :func:`paper_blade` (the paper's blade–absorber model,
from :class:`~tunedimpact.structures.parameters.Parameters` or a physical design) and
:func:`impact_oscillator` (the 1-DOF impact oscillator), registered by name in
:mod:`.builders` (:func:`build_structure`, for specs and design files), and
:func:`multi_absorber_blade` (the paper's blade with several absorbers, each an
:class:`Absorber`; :func:`multi_absorber_tuning` for the tuning band), and
:func:`bladed_disk` (N coupled blade–absorber sectors, engine-order travelling-wave forcing,
:class:`Mistuning`), and :func:`flexible_blade` (a rotating Hermite-element beam reduced to
m modes with a :class:`BeamAbsorber` anywhere along the span; :class:`FlexibleBladeDesign`
in physical units). :mod:`.parameters` holds the paper's
dimensionless model (M, K(σ), C(σ), the impact laws) and :mod:`.units` the physical designs
and design files. Nothing here imports from the layers above.
"""

from ._structure import EngineOrderForcing, Stops, Structure, TuningFamily
from .bladed_disk import Mistuning, bladed_disk, coupling_from_frequencies, excited_harmonic
from .builders import BUILDERS, StructureBuilder, build_structure, register_builder
from .flexible_blade import BeamAbsorber, FlexibleBladeDesign, flexible_blade
from .impact_oscillator import impact_oscillator
from .linear_system import Constraint, LinearSystem
from .multi_absorber import Absorber, multi_absorber_blade, multi_absorber_tuning
from .paper_blade import paper_blade, paper_blade_tuning, paper_parameters

__all__ = [
    "BUILDERS",
    "StructureBuilder",
    "build_structure",
    "register_builder",
    "EngineOrderForcing",
    "Constraint",
    "LinearSystem",
    "Stops",
    "Structure",
    "TuningFamily",
    "impact_oscillator",
    "BeamAbsorber",
    "FlexibleBladeDesign",
    "flexible_blade",
    "Absorber",
    "multi_absorber_blade",
    "multi_absorber_tuning",
    "paper_blade",
    "paper_blade_tuning",
    "paper_parameters",
    "Mistuning",
    "bladed_disk",
    "coupling_from_frequencies",
    "excited_harmonic",
]
