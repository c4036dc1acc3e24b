"""tunedimpact: tuned impact absorbers for rotating flexible structures.

The folders follow the data flow: ``structures`` (what is modelled) → ``engine`` (free flight,
crossings, the event loop) → ``analysis`` (linear, orbits, sweeps) and ``studies`` (specs,
stores, executors) → presentation (``figures``, ``cli``, ``reproduce``); arrows point down only
(docs/architecture.md). Everything public is re-exported here.
"""

from . import structures as structures
from .analysis import cyclic as cyclic
from .analysis import mistuning as mistuning
from .analysis import structural_linear as structural_linear
from .analysis import structural_orbits as structural_orbits
from .analysis import travelling_wave as travelling_wave
from .analysis.linear import campbell as campbell
from .analysis.linear import complex_amplitudes as complex_amplitudes
from .analysis.linear import critical_force as critical_force
from .analysis.linear import frequency_curves as frequency_curves
from .analysis.linear import linear_response as linear_response
from .analysis.linear import locked_frequencies as locked_frequencies
from .analysis.linear import locked_resonance_speeds as locked_resonance_speeds
from .analysis.linear import locked_response as locked_response
from .analysis.linear import modal_ratios as modal_ratios
from .analysis.linear import natural_frequencies as natural_frequencies
from .analysis.linear import no_resonance_band as no_resonance_band
from .analysis.linear import perfect_tuning_amplitude as perfect_tuning_amplitude
from .analysis.linear import resonance_speeds as resonance_speeds
from .analysis.linear import resonance_vs_tuning as resonance_vs_tuning
from .analysis.linear import response_denominator as response_denominator
from .analysis.linear import steady_state as steady_state
from .analysis.optimize import load_optimize as load_optimize
from .analysis.optimize import optimize_design as optimize_design
from .analysis.orbits import Orbit as Orbit
from .analysis.orbits import SymmetricOrbit as SymmetricOrbit
from .analysis.orbits import bifurcating_orbit as bifurcating_orbit
from .analysis.orbits import bifurcations_dataset as bifurcations_dataset
from .analysis.orbits import follow_branch as follow_branch
from .analysis.orbits import locate_bifurcations as locate_bifurcations
from .analysis.orbits import orbit_curve as orbit_curve
from .analysis.orbits import periodic_orbit as periodic_orbit
from .analysis.orbits import response_curve as response_curve
from .analysis.orbits import symmetric_orbits as symmetric_orbits
from .analysis.peak_tracking import find_peak as find_peak
from .analysis.peak_tracking import track_peak as track_peak
from .analysis.sweeps import LOCKED_DAMPING as LOCKED_DAMPING
from .analysis.sweeps import bifurcation_diagram as bifurcation_diagram
from .analysis.sweeps import lyapunov_exponent as lyapunov_exponent
from .analysis.sweeps import peak_grid as peak_grid
from .analysis.sweeps import peak_response as peak_response
from .analysis.travelling_wave import TravellingWaveOrbit as TravellingWaveOrbit
from .analysis.travelling_wave import travelling_wave_curve as travelling_wave_curve
from .analysis.travelling_wave import travelling_wave_orbit as travelling_wave_orbit
from .engine.simulate import HybridModel as HybridModel
from .engine.simulate import Simulation as Simulation
from .engine.simulate import Status as SimulationStatus
from .engine.simulate import SteadyState as SteadyState
from .engine.simulate import impact_map as impact_map
from .engine.simulate import simulate as simulate
from .engine.simulate import steady_state as simulated_steady_state
from .structures import Absorber as Absorber
from .structures import Constraint as Constraint
from .structures import EngineOrderForcing as EngineOrderForcing
from .structures import LinearSystem as LinearSystem
from .structures import Mistuning as Mistuning
from .structures import Stops as Stops
from .structures import Structure as Structure
from .structures import TuningFamily as TuningFamily
from .structures import bladed_disk as bladed_disk
from .structures import impact_oscillator as impact_oscillator
from .structures import multi_absorber_blade as multi_absorber_blade
from .structures import multi_absorber_tuning as multi_absorber_tuning
from .structures import paper_blade as paper_blade
from .structures import paper_blade_tuning as paper_blade_tuning
from .structures.parameters import IMPACT_LAWS as IMPACT_LAWS
from .structures.parameters import ParameterError as ParameterError
from .structures.parameters import Parameters as Parameters
from .structures.parameters import apply_impact as apply_impact
from .structures.parameters import damping_matrix as damping_matrix
from .structures.parameters import energy as energy
from .structures.parameters import impact_coefficient as impact_coefficient
from .structures.parameters import mass_matrix as mass_matrix
from .structures.parameters import modes as modes
from .structures.parameters import stiffness_matrix as stiffness_matrix
from .structures.units import Design as Design
from .structures.units import DesignError as DesignError
from .structures.units import DesignFile as DesignFile
from .structures.units import dimensionless_force as dimensionless_force
from .structures.units import load_design as load_design
from .structures.units import parse_quantity as parse_quantity
from .structures.units import physical_angle as physical_angle
from .structures.units import physical_force as physical_force
from .structures.units import sigma_from_speed as sigma_from_speed
from .structures.units import speed_from_sigma as speed_from_sigma
from .structures.units import tip_displacement as tip_displacement
from .studies.study import load_spec as load_spec
from .studies.study import make_executor as make_executor
from .studies.study import open_study as open_study
from .studies.study import run_study as run_study


def _installed_version() -> str:
    # One source of truth: the version in pyproject.toml, as installed.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tunedimpact")
    except PackageNotFoundError:
        return "unknown"


__version__ = _installed_version()

__all__ = [
    "LOCKED_DAMPING",
    "Constraint",
    "LinearSystem",
    "bifurcation_diagram",
    "load_spec",
    "lyapunov_exponent",
    "make_executor",
    "open_study",
    "peak_grid",
    "peak_response",
    "find_peak",
    "track_peak",
    "load_optimize",
    "optimize_design",
    "run_study",
    "IMPACT_LAWS",
    "ParameterError",
    "Parameters",
    "apply_impact",
    "damping_matrix",
    "energy",
    "impact_coefficient",
    "mass_matrix",
    "modes",
    "stiffness_matrix",
    "campbell",
    "complex_amplitudes",
    "critical_force",
    "frequency_curves",
    "linear_response",
    "locked_frequencies",
    "locked_resonance_speeds",
    "locked_response",
    "modal_ratios",
    "natural_frequencies",
    "no_resonance_band",
    "perfect_tuning_amplitude",
    "resonance_speeds",
    "resonance_vs_tuning",
    "response_denominator",
    "steady_state",
    "Design",
    "DesignError",
    "DesignFile",
    "dimensionless_force",
    "load_design",
    "parse_quantity",
    "physical_angle",
    "physical_force",
    "sigma_from_speed",
    "speed_from_sigma",
    "tip_displacement",
    "Orbit",
    "SymmetricOrbit",
    "bifurcating_orbit",
    "bifurcations_dataset",
    "follow_branch",
    "locate_bifurcations",
    "orbit_curve",
    "periodic_orbit",
    "response_curve",
    "symmetric_orbits",
    "HybridModel",
    "Simulation",
    "SimulationStatus",
    "SteadyState",
    "impact_map",
    "simulate",
    "simulated_steady_state",
    "structural_linear",
    "structural_orbits",
    "structures",
    "EngineOrderForcing",
    "Stops",
    "Structure",
    "TuningFamily",
    "impact_oscillator",
    "Absorber",
    "multi_absorber_blade",
    "multi_absorber_tuning",
    "paper_blade",
    "paper_blade_tuning",
    "cyclic",
    "mistuning",
    "Mistuning",
    "bladed_disk",
    "travelling_wave",
    "TravellingWaveOrbit",
    "travelling_wave_curve",
    "travelling_wave_orbit",
]

# Registers the analyses of tunedimpact.analysis with the study engine, which never imports
# them itself (the arrow points from the analyses to the studies, not back).
from .analysis import registry as _registry  # noqa: E402, F401
