from .wrapper2021 import SUCCESS_STEPS, Wrapper2021, validate_action

__all__ = ["Wrapper2021", "SUCCESS_STEPS", "validate_action"]
