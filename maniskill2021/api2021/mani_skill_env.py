"""`mani_skill.env` for 2021 entries. In 2021 importing it registered the ManiSkill envs with gym; here it
registers the 2021 ids (backed by `maniskill2021.api2021.env.Env2021`). Only the evaluator makes this
module importable, and only while it evaluates a 2021 entry; the 2021 env classes themselves are not here."""
from maniskill2021 import ENV_IDS  # noqa: F401 (2021 entries may read it)
from maniskill2021.api2021.env import Env2021, register_2021_ids

register_2021_ids()

__all__ = ["ENV_IDS", "Env2021"]
