"""`python -m spec2021`: the registered tasks, one line each (env id, arms, masks, object category, column)."""
from .tasks import TASKS

for spec in TASKS.values():
    print(f"{spec.env_id:24s} arms={spec.arms}  masks={','.join(spec.masks):28s} objects={spec.object_category:16s} "
          f"column={spec.column}")
