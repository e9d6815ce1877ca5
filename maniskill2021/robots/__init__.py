from .agents import CONTROL_MODE, MobilePanda2021, agent_class
from .assets import patched_urdf
from .controller import Controller2021, Controller2021Config, controlled_joint_names, lpf_alpha

__all__ = ["CONTROL_MODE", "MobilePanda2021", "agent_class", "patched_urdf", "Controller2021",
           "Controller2021Config", "controlled_joint_names", "lpf_alpha"]
