"""tunedimpact: tuned impact absorbers for rotating flexible structures.

The data flow is parameters → matrices → free flight → impacts → simulation / periodic
orbits → sweeps and studies → figures / CLI; each stage is one module.
"""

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

__version__ = "0.1.0"

__all__ = [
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
]
