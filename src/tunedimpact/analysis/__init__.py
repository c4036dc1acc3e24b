"""Analyses of a structure: linear response, periodic orbits, continuation, sweeps and peak
response.

Each module takes the paper's :class:`~tunedimpact.structures.parameters.Parameters` or a
:class:`~tunedimpact.structures.Structure` and calls the engine below it. The study engine
learns of the analyses it can run from :mod:`~tunedimpact.analysis.registry`, which the package
imports; :mod:`tunedimpact.studies` never imports this folder.
"""

from .travelling_wave import TravellingWaveOrbit as TravellingWaveOrbit
from .travelling_wave import travelling_wave_curve as travelling_wave_curve
from .travelling_wave import travelling_wave_orbit as travelling_wave_orbit

__all__ = ["TravellingWaveOrbit", "travelling_wave_curve", "travelling_wave_orbit"]
