"""2021-style entry point: the evaluator imports `UserPolicy` from here (this folder on PYTHONPATH)."""
from submission import UserPolicy

__all__ = ["UserPolicy"]
