from .ms1 import MS1Wrapper, SUCCESS_STEPS, validate_action

__all__ = ["MS1Wrapper", "SUCCESS_STEPS", "validate_action"]
