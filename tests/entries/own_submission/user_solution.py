"""An entry laid out like the kit's (user_solution.py + a `submission` package) whose policy does nothing.

The evaluator must score this package, not the kit's `submission`: zero actions open no drawer (success 0),
where the kit's own policy succeeds.
"""
from submission import UserPolicy

__all__ = ["UserPolicy"]
