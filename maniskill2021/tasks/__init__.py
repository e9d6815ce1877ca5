from .cabinet import OpenCabinetDoorEnv, OpenCabinetDrawerEnv
from .move_bucket import MoveBucketEnv
from .push_chair import PushChairEnv

TASK_CLASSES = {
    "OpenCabinetDoor": OpenCabinetDoorEnv,
    "OpenCabinetDrawer": OpenCabinetDrawerEnv,
    "PushChair": PushChairEnv,
    "MoveBucket": MoveBucketEnv,
}
__all__ = ["TASK_CLASSES", "OpenCabinetDoorEnv", "OpenCabinetDrawerEnv", "PushChairEnv", "MoveBucketEnv"]
