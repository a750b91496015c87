"""FSM Beam physics core: Huston's finite-segment method with Kane's equations (Jin et al. 2000).

Data flow: BeamSpec → discretise() → SegmentModel → Simulation(model, base).step_to(t) → outputs.
Pure numpy/scipy; never imports pythonfmu, fmpy or matplotlib.
"""

from .articulated import accelerations_recursive
from .base import BasePiece, SampledBase
from .beam import BeamSpec, Material, Section, Sectional, sectional_properties
from .cam import CAM_LAWS, CamOutputs, CamProfile
from .cam_drive import CamDrive
from .discretise import discretise, resolve_dofs
from .drive import DriveOutputs, SpinUp
from .errors import FsmError
from .integrate import METHODS, Stepper, make_stepper
from .kane import accelerations, inertia_bias, mass_matrix, speed_jump
from .kinematics import BaseState, forward, partials
from .loads import generalized_forces
from .model import SegmentModel
from .outputs import Outputs, outputs
from .simulation import SCALARS, Simulation, SimulationState, scalars_of, simulate
from .sizing import Sizing, choose_segments
from .statics import equilibrium, highest_frequency, linearise, natural_frequencies
from .system import BeamSystem

__all__ = [
    # description and model
    "BeamSpec", "Material", "Section", "Sectional", "sectional_properties", "discretise", "resolve_dofs",
    "SegmentModel",
    # base motion and cam laws
    "BaseState", "BasePiece", "SampledBase", "CamProfile", "CamOutputs", "CAM_LAWS", "CamDrive", "SpinUp",
    "DriveOutputs",
    # equations (eqs. 8-23)
    "forward", "partials", "mass_matrix", "inertia_bias", "generalized_forces", "accelerations",
    "accelerations_recursive",
    "speed_jump", "BeamSystem",
    # statics and modes
    "equilibrium", "linearise", "natural_frequencies", "highest_frequency",
    # simulation
    "make_stepper", "Stepper", "METHODS", "Simulation", "SimulationState", "simulate", "scalars_of", "SCALARS",
    "Outputs", "outputs",
    # model sizing (issue 5)
    "Sizing", "choose_segments",
    # errors
    "FsmError",
]
