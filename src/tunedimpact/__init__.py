"""tunedimpact: tuned impact absorbers for rotating flexible structures.

The data flow is parameters → matrices → free flight → impacts → simulation / periodic
orbits → sweeps and studies → figures / CLI; each stage is one module.
"""

from . import structural_linear as structural_linear
from . import structural_orbits as structural_orbits
from . import structures as structures
from .flight import LinearSystem as LinearSystem
from .linear import campbell as campbell
from .linear import complex_amplitudes as complex_amplitudes
from .linear import critical_force as critical_force
from .linear import frequency_curves as frequency_curves
from .linear import linear_response as linear_response
from .linear import locked_frequencies as locked_frequencies
from .linear import locked_resonance_speeds as locked_resonance_speeds
from .linear import locked_response as locked_response
from .linear import modal_ratios as modal_ratios
from .linear import natural_frequencies as natural_frequencies
from .linear import no_resonance_band as no_resonance_band
from .linear import perfect_tuning_amplitude as perfect_tuning_amplitude
from .linear import resonance_speeds as resonance_speeds
from .linear import resonance_vs_tuning as resonance_vs_tuning
from .linear import response_denominator as response_denominator
from .linear import steady_state as steady_state
from .model import IMPACT_LAWS as IMPACT_LAWS
from .model import ParameterError as ParameterError
from .model import Parameters as Parameters
from .model import apply_impact as apply_impact
from .model import damping_matrix as damping_matrix
from .model import energy as energy
from .model import impact_coefficient as impact_coefficient
from .model import mass_matrix as mass_matrix
from .model import modes as modes
from .model import stiffness_matrix as stiffness_matrix
from .orbits import Orbit as Orbit
from .orbits import SymmetricOrbit as SymmetricOrbit
from .orbits import bifurcating_orbit as bifurcating_orbit
from .orbits import bifurcations_dataset as bifurcations_dataset
from .orbits import follow_branch as follow_branch
from .orbits import locate_bifurcations as locate_bifurcations
from .orbits import orbit_curve as orbit_curve
from .orbits import periodic_orbit as periodic_orbit
from .orbits import response_curve as response_curve
from .orbits import symmetric_orbits as symmetric_orbits
from .simulate import HybridModel as HybridModel
from .simulate import Simulation as Simulation
from .simulate import Status as SimulationStatus
from .simulate import SteadyState as SteadyState
from .simulate import impact_map as impact_map
from .simulate import simulate as simulate
from .simulate import steady_state as simulated_steady_state
from .structures import EngineOrderForcing as EngineOrderForcing
from .structures import Stops as Stops
from .structures import Structure as Structure
from .structures import TuningFamily as TuningFamily
from .structures import impact_oscillator as impact_oscillator
from .structures import paper_blade as paper_blade
from .structures import paper_blade_tuning as paper_blade_tuning
from .study import load_spec as load_spec
from .study import make_executor as make_executor
from .study import open_study as open_study
from .study import run_study as run_study
from .sweeps import LOCKED_DAMPING as LOCKED_DAMPING
from .sweeps import bifurcation_diagram as bifurcation_diagram
from .sweeps import lyapunov_exponent as lyapunov_exponent
from .sweeps import peak_grid as peak_grid
from .sweeps import peak_response as peak_response
from .units import Design as Design
from .units import DesignError as DesignError
from .units import DesignFile as DesignFile
from .units import dimensionless_force as dimensionless_force
from .units import load_design as load_design
from .units import parse_quantity as parse_quantity
from .units import physical_angle as physical_angle
from .units import physical_force as physical_force
from .units import sigma_from_speed as sigma_from_speed
from .units import speed_from_sigma as speed_from_sigma
from .units import tip_displacement as tip_displacement

__version__ = "0.1.0"

__all__ = [
    "LOCKED_DAMPING",
    "LinearSystem",
    "bifurcation_diagram",
    "load_spec",
    "lyapunov_exponent",
    "make_executor",
    "open_study",
    "peak_grid",
    "peak_response",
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
    "paper_blade",
    "paper_blade_tuning",
]
