"""jetocp: model, simulate, control and optimise an AUV-fed water jetpack with CasADi + IPOPT."""
from .errors import InputError, JetocpError, ParameterError, SolverError
from .models import ModelSet, models
from .params import AUV, Conventions, Environment, Hydraulics, Jetpack, Parameters, default, preset, thesis

__version__ = "0.1.0"
__all__ = [
    "AUV", "Conventions", "Environment", "Hydraulics", "Jetpack", "Parameters", "default",
    "preset", "thesis", "models", "ModelSet", "InputError", "JetocpError", "ParameterError",
    "SolverError",
]
