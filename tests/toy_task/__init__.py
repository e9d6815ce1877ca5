"""A fifth task made through the kit's public hooks only, the way an extension (or a new task of the kit) is:
"ToyBox", a dual-arm task whose box already stands on the target, solved by keeping still.

One module per file a task of the kit takes, and nothing else:
  spec.py    its TaskSpec                (in the kit: its entry in spec2021/tasks.py)
  objects.py its object generator        (in the kit: a module of maniskill2021/objects/)
  env.py     its ManiSkill3 env          (in the kit: a module of maniskill2021/tasks/)
  plan.py    its HRM plan                (in the kit: a module of submission/hrm/)
plus the file generated from them: its entry in the splits file (procedural.write_splits).
"""
from . import env, objects, plan, spec  # noqa: F401  (importing registers the task with every layer)

MODULES = ("spec", "objects", "env", "plan")
