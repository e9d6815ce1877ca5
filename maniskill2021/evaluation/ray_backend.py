"""Episodes as Ray tasks: one actor per worker keeps its env and policy warm, results stream back as they finish.

The actors run the very same `run_job` as the local process pool, so for the same levels the two backends
produce the same episodes (checked by a test on the final agent-vector fingerprint).
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Iterator


def _actor_class():
    import ray

    @ray.remote(num_cpus=1)
    class EpisodeWorker:
        def __init__(self, config: dict, root: str):
            if root not in sys.path:
                sys.path.insert(0, root)
            sys.path.insert(0, str(Path(root) / "tools"))
            import local_eval

            self._local_eval = local_eval
            local_eval._worker_init(config)

        def run(self, job) -> dict:
            return self._local_eval.run_job(tuple(job))

    return EpisodeWorker


def run_on_ray(address: str, jobs: list, config: dict, workers: int, root: Path) -> Iterator[dict]:
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":
            ray.init(num_cpus=max(workers, 1), include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": {"PYTHONPATH": str(root)}})
        else:
            ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": {"PYTHONPATH": str(root)}})
    try:
        worker_cls = _actor_class()
        actors = [worker_cls.remote(config, str(root)) for _ in range(max(workers, 1))]
        pending = {}
        queue = list(jobs)
        for actor in actors:
            if queue:
                pending[actor.run.remote(queue.pop(0))] = actor
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            actor = pending.pop(ref)
            if queue:
                pending[actor.run.remote(queue.pop(0))] = actor
            yield ray.get(ref)
    finally:
        if started_here:
            ray.shutdown()


def map_on_ray(address: str, fn, jobs: list, workers: int, root: Path) -> Iterator:
    """Run a picklable module-level function over jobs as Ray tasks (at most `workers` at a time), in completion order."""
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        kwargs = {"num_cpus": max(workers, 1), "include_dashboard": False} if address == "local" else {"address": address}
        ray.init(log_to_driver=False, runtime_env={"env_vars": {"PYTHONPATH": str(root)}}, **kwargs)
    try:
        remote = ray.remote(num_cpus=1)(fn)
        queue, pending = list(jobs), []
        while queue or pending:
            while queue and len(pending) < max(workers, 1):
                pending.append(remote.remote(queue.pop(0)))
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started_here:
            ray.shutdown()
