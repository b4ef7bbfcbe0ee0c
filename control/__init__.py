"""Controllers that compose the layers: `ReferenceController` (gait -> MPC -> WBC), the joint-space
`JointGaitController` (Ji-Dog 4), and later policy and residual controllers."""
from .base import Controller, ControllerFault
from .factory import make_reference_controller
from .reference import ReferenceConfig, ReferenceController

__all__ = ["Controller", "ControllerFault", "ReferenceConfig", "ReferenceController", "make_reference_controller"]
