from .agents import ARM_DYNAMICS, CONTROL_MODE, DEFAULT_ARM_DYNAMICS, MobilePanda2021, agent_class
from .assets import patched_urdf
from .controller import Controller2021, Controller2021Config, controlled_joint_names, lpf_alpha

__all__ = ["ARM_DYNAMICS", "CONTROL_MODE", "DEFAULT_ARM_DYNAMICS", "MobilePanda2021", "agent_class", "patched_urdf",
           "Controller2021", "Controller2021Config", "controlled_joint_names", "lpf_alpha"]
