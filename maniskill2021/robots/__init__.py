from .agents import CONTROL_MODE, MobilePanda2021, agent_class
from .assets import patched_urdf
from .controller import MS1Controller, MS1ControllerConfig, controlled_joint_names, lpf_alpha

__all__ = ["CONTROL_MODE", "MobilePanda2021", "agent_class", "patched_urdf", "MS1Controller",
           "MS1ControllerConfig", "controlled_joint_names", "lpf_alpha"]
