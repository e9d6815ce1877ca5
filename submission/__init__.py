"""The challenge entry: `UserPolicy(env_name)` dispatching per task to the HRM or the learned ensemble."""
from .user_policy import UserPolicy, available_policies

__all__ = ["UserPolicy", "available_policies"]
