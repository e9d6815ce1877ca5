"""Episodes in watched worker processes: an entry that crashes, hangs or eats memory costs one episode, not the run.

Each worker is a long-lived child process (its env and policy stay warm between episodes) that reports every
stage of an episode to the parent over a socket: "setup" when it takes a job, then "reset", and "act" / "step"
for each step, then "done" with the episode's result. The parent alone keeps the clocks, so a decision that
never returns, even inside native code that no signal in the child could interrupt, is still caught:

- set-up (worker start, then policy import and `__init__` and the env build): `Limits.setup_s` each;
- the episode from its reset to its last step: `Limits.episode_s`;
- each `act` call: `Limits.decision_s`.

A worker that outlives a limit is killed (after a stack dump of where it was) and one that dies is buried; either
way its episode is recorded as a timeout or a crash, with the stage and step it reached, and a fresh worker takes
the next job. Each worker's private writable memory is capped (`RLIMIT_DATA`, `Limits.memory_gb`): an entry that
allocates without bound gets a MemoryError, which ends its episode as a crash and retires the worker.
"""
from __future__ import annotations

import os
import pickle
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Iterable, Iterator, Optional

from .episodes import EpisodeResult

REPO_ROOT = Path(__file__).resolve().parents[2]
_CHILD_COMMAND = ("import sys; from maniskill2021.evaluation.supervisor import worker_main; "
                  "worker_main(int(sys.argv[1]), int(sys.argv[2]))")
_STAGE_WORDS = {"boot": "worker start", "setup": "set-up (policy import and __init__, env build)", "reset": "reset"}


@dataclass(frozen=True)
class Limits:
    decision_s: float = 10.0   # one act() call
    episode_s: float = 600.0   # reset to last step
    setup_s: float = 600.0     # worker start, and separately policy import + __init__ + env build
    memory_gb: float = 16.0    # private writable memory per worker (GiB); 0 = no cap

    def __post_init__(self):
        for name in ("decision_s", "episode_s", "setup_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be a positive number of seconds, got {getattr(self, name)!r}")
        if self.memory_gb < 0:
            raise ValueError(f"memory_gb must be >= 0 (0 = no cap), got {self.memory_gb!r}")


def add_limit_arguments(parser) -> None:
    group = parser.add_argument_group("protection: each worker is a child process with these limits")
    group.add_argument("--decision-limit", type=float, default=Limits.decision_s, metavar="SECONDS",
                       help="longest one act() call may take; over it the episode is a timeout (default %(default)s)")
    group.add_argument("--episode-limit", type=float, default=Limits.episode_s, metavar="SECONDS",
                       help="longest one episode (reset to last step) may take (default %(default)s)")
    group.add_argument("--setup-limit", type=float, default=Limits.setup_s, metavar="SECONDS",
                       help="longest a worker may take to start, and then to import and construct the policy "
                            "and build the env (default %(default)s)")
    group.add_argument("--memory-limit-gb", type=float, default=Limits.memory_gb, metavar="GIB",
                       help="cap on each worker's private writable memory (RLIMIT_DATA), 0 = none; a warm "
                            "worker uses about 0.9 GiB (default %(default)s)")


def limits_from_args(args) -> Limits:
    return Limits(decision_s=args.decision_limit, episode_s=args.episode_limit, setup_s=args.setup_limit,
                  memory_gb=args.memory_limit_gb)


def death_message(returncode: int) -> str:
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = "unknown signal"
        return f"worker died: signal {-returncode} ({name})"
    return f"worker died: exit code {returncode}"


def where(stage: str, steps: int) -> str:
    if stage == "act":
        return f"act of step {steps + 1}"
    if stage == "step":
        return f"env step {steps + 1}"
    return _STAGE_WORDS.get(stage, stage)


def pick_job(queue: list, env_key: Optional[tuple]) -> int:
    """Index of the next job for a worker: one on the env it has warm if any, else the first."""
    for i, (env_id, split, _) in enumerate(queue):
        if (env_id, split) == env_key:
            return i
    return 0


def is_out_of_memory(result: dict) -> bool:
    return (result.get("error") or "").startswith("MemoryError")


def out_of_memory_result(result: dict, memory_gb: float) -> dict:
    cap = f"limit {memory_gb:g} GiB per worker" if memory_gb else "no per-worker limit set"
    return dict(result, error_kind="crash", error=f"worker out of memory ({cap}): {result['error']}")


class _Worker:
    """The parent's handle on one child: its process, its socket, and what it last said it was doing."""

    def __init__(self, settings: dict):
        parent_end, child_end = socket.socketpair()
        # where the child's faulthandler writes its stack: a file without a name, shared by descriptor, so
        # nothing is left on disk whoever dies first
        self.trace = tempfile.TemporaryFile()
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        self.proc = subprocess.Popen([sys.executable, "-c", _CHILD_COMMAND, str(child_end.fileno()), str(os.getpid())],
                                     pass_fds=(child_end.fileno(), self.trace.fileno()), stdin=subprocess.DEVNULL,
                                     env=env)
        child_end.close()
        self.conn = Connection(parent_end.detach())
        self.jobs_taken = 0
        self.job = None
        self.env_key = None
        self.retiring = False
        self._send(dict(settings, trace_fd=self.trace.fileno()))

    def assign(self, job: tuple, now: float) -> None:
        self.job = job
        self.stage = "setup" if self.jobs_taken else "boot"
        self.steps, self.model_id = 0, None
        self.assigned_at = self.stage_since = now
        self.episode_since = None
        self.jobs_taken += 1
        self._send(job)

    def hear(self, message: tuple, now: float) -> Optional[dict]:
        """Update from one message; return the episode's result when it is done."""
        kind = message[0]
        if kind == "setup":
            self.stage, self.stage_since = "setup", now
        elif kind == "stage":
            _, self.stage, self.steps, self.model_id = message
            self.stage_since = now
            if self.stage == "reset":
                self.episode_since = now
        elif kind == "done":
            _, result, self.retiring = message
            self.env_key = (self.job[0], self.job[1])
            self.job = None
            return result
        return None

    def deadline(self, limits: Limits) -> tuple[float, str]:
        """(when the current stage runs out of time, which limit that is)."""
        if self.stage in ("boot", "setup"):
            return self.stage_since + limits.setup_s, "setup"
        episode_end = self.episode_since + limits.episode_s
        if self.stage == "act" and self.stage_since + limits.decision_s < episode_end:
            return self.stage_since + limits.decision_s, "decision"
        return episode_end, "episode"

    def lost_episode(self, error: str, kind: str, now: float) -> dict:
        env_id, split, level = self.job
        started = self.episode_since if self.episode_since is not None else self.assigned_at
        return EpisodeResult(env_id, split, level, model_id=self.model_id, steps=self.steps, seconds=now - started,
                             error=error, error_kind=kind, error_stage=self.stage,
                             traceback=self.read_trace() or None).to_json()

    def dump_stack_and_kill(self) -> None:
        """Ask the child's faulthandler where it is (answered even from inside a hung native call), then kill."""
        try:
            self.proc.send_signal(signal.SIGUSR1)
            settle = time.monotonic() + 1.0
            while time.monotonic() < settle and os.fstat(self.trace.fileno()).st_size == 0:
                time.sleep(0.02)
            time.sleep(0.05)  # the dump is a few writes; let it finish
        except OSError:
            pass
        self.kill()

    def kill(self) -> int:
        if self.proc.poll() is None:
            self.proc.kill()
        return self.proc.wait()

    def reap(self) -> int:
        """Exit status of a child whose socket closed (it may take a moment to finish dying)."""
        try:
            return self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            return self.kill()

    def read_trace(self) -> str:
        try:
            fd = self.trace.fileno()
            return os.pread(fd, os.fstat(fd).st_size, 0).decode(errors="replace").strip()
        except (OSError, ValueError):
            return ""

    def ask_to_stop(self) -> None:
        if self.proc.poll() is None:
            self._send(None)

    def wait_or_kill(self, timeout_s: float) -> None:
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()

    def discard(self) -> None:
        self.conn.close()
        self.trace.close()

    def _send(self, message) -> None:
        try:
            self.conn.send(message)
        except OSError:
            pass  # the child is gone: its socket reads end-of-file, and the parent's watch loop buries it


class EpisodeSupervisor:
    """Runs jobs on `workers` watched child processes; yields one result per job, in completion order.

    Workers stay alive between `run` calls (a Ray actor runs one job per call); `close` stops them.
    """

    def __init__(self, config: dict, limits: Limits = Limits(), workers: int = 1):
        if workers < 1:
            raise ValueError(f"a supervisor needs at least one worker, got {workers}")
        self.settings = {"config": config, "memory_gb": limits.memory_gb}
        self.limits = limits
        self.size = workers
        self.workers: list[_Worker] = []

    def run(self, jobs: Iterable[tuple]) -> Iterator[dict]:
        queue = [tuple(j) for j in jobs]
        try:
            while queue or any(w.job is not None for w in self.workers):
                self._hand_out(queue)
                yield from self._watch_once()
        except BaseException:
            self.close(graceful=False)  # an interrupted run (Ctrl-C) leaves no workers behind, and waits for none
            raise

    def close(self, graceful: bool = True) -> None:
        """Stop all workers: asked together and given a few seconds in all (`graceful`), or killed at once."""
        if graceful:
            for worker in self.workers:
                worker.ask_to_stop()
            deadline = time.monotonic() + 5.0
            for worker in self.workers:
                worker.wait_or_kill(max(0.0, deadline - time.monotonic()))
        for worker in self.workers:
            worker.kill()
            worker.discard()
        self.workers = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _hand_out(self, queue: list) -> None:
        now = time.monotonic()
        for worker in self.workers:
            if queue and worker.job is None and not worker.retiring:
                worker.assign(queue.pop(pick_job(queue, worker.env_key)), now)
        while queue and len(self.workers) < self.size:
            worker = _Worker(self.settings)
            self.workers.append(worker)
            worker.assign(queue.pop(0), now)

    def _watch_once(self) -> list[dict]:
        now = time.monotonic()
        deadlines = [w.deadline(self.limits)[0] for w in self.workers if w.job is not None]
        # woken by any message or death; at the latest by the next deadline (and each second, for Ctrl-C)
        timeout = min(max(0.0, min(deadlines, default=now + 1.0) - now), 1.0)
        ready = wait([w.conn for w in self.workers], timeout)
        results = []
        for worker in [w for w in self.workers if w.conn in ready]:
            results.extend(self._read(worker))
        now = time.monotonic()
        for worker in [w for w in self.workers if w.job is not None]:
            deadline, limit = worker.deadline(self.limits)
            if now >= deadline:
                results.append(self._time_out(worker, limit, now))
        return results

    def _read(self, worker: _Worker) -> list[dict]:
        results = []
        try:
            while worker.conn.poll():
                result = worker.hear(worker.conn.recv(), time.monotonic())
                if result is not None:
                    results.append(result)
        except (EOFError, OSError, pickle.UnpicklingError) as err:  # end of file, or a message cut off by the death
            returncode = worker.reap()
            if worker.job is not None:
                message = f"{death_message(returncode)} in {where(worker.stage, worker.steps)}"
                if not isinstance(err, EOFError):
                    message += f" (last message unreadable: {type(err).__name__})"
                results.append(worker.lost_episode(message, "crash", time.monotonic()))
            self._remove(worker)
            return results
        if worker.retiring and worker.job is None:
            worker.reap()
            self._remove(worker)
        return results

    def _time_out(self, worker: _Worker, limit: str, now: float) -> dict:
        if limit == "decision":
            message = f"timeout: act of step {worker.steps + 1} took longer than the {self.limits.decision_s:g} s decision limit"
        elif limit == "episode":
            message = (f"timeout: the episode took longer than the {self.limits.episode_s:g} s episode limit "
                       f"(in {where(worker.stage, worker.steps)})")
        else:
            message = f"timeout: {where(worker.stage, worker.steps)} took longer than the {self.limits.setup_s:g} s set-up limit"
        worker.dump_stack_and_kill()
        result = worker.lost_episode(message, "timeout", now)
        self._remove(worker)
        return result

    def _remove(self, worker: _Worker) -> None:
        worker.discard()
        self.workers.remove(worker)


def run_jobs(jobs: Iterable[tuple], config: dict, limits: Optional[Limits], workers: int = 1) -> Iterator[dict]:
    """Results of `jobs` in completion order: on watched workers under `limits`, or in this process when `limits`
    is None (unprotected: a crash or hang of the entry is this process's, for debugging)."""
    if limits is None:
        from .jobs import EpisodeJobRunner

        runner = EpisodeJobRunner(config)
        try:
            for job in jobs:
                yield runner.run(tuple(job))
        finally:
            runner.close()
    else:
        with EpisodeSupervisor(config, limits, workers) as supervisor:
            yield from supervisor.run(jobs)


# ---- the child side ----

def worker_main(fd: int, parent_pid: int) -> None:
    """Child loop: take jobs from the socket, run them, report each stage and the result."""
    _die_with_parent(parent_pid)
    # Ctrl-C in the terminal reaches the whole process group: the parent alone decides, and kills its workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = Connection(fd)
    settings = conn.recv()
    _report_crashes_to(settings["trace_fd"])
    apply_memory_limit(settings["memory_gb"])
    from .jobs import EpisodeJobRunner

    runner = EpisodeJobRunner(settings["config"])

    def watch(stage, result):
        conn.send(("stage", stage, result.steps, result.model_id))

    while True:
        try:
            job = conn.recv()
        except EOFError:
            break
        if job is None:
            _exit_now()
        conn.send(("setup",))
        result = runner.run(tuple(job), watch=watch)
        out_of_memory = is_out_of_memory(result)
        if out_of_memory:
            # whatever the entry holds stays held: free it so the report itself can be sent, then retire
            runner.drop()
            import gc

            gc.collect()
            result = out_of_memory_result(result, settings["memory_gb"])
        conn.send(("done", result, out_of_memory))
        if out_of_memory:
            conn.close()
            _exit_now()
    _exit_now()


def _exit_now() -> None:
    """Exit without the interpreter's teardown: nothing of the env or the policy needs saving, and tearing down
    the renderer and torch takes seconds. What the entry printed is flushed first."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    os._exit(0)


def apply_memory_limit(memory_gb: float) -> None:
    """Cap private writable memory (RLIMIT_DATA), not address space: lavapipe, torch and CUDA reserve large
    inaccessible ranges (a warm worker's address space is ~3 GiB against ~0.9 GiB of data) that RLIMIT_AS would count."""
    if not memory_gb:
        return
    import resource

    limit = int(memory_gb * 2**30)
    _, hard = resource.getrlimit(resource.RLIMIT_DATA)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_DATA, (limit, hard))


def _report_crashes_to(fd: int) -> None:
    import faulthandler

    faulthandler.enable(file=fd, all_threads=True)
    faulthandler.register(signal.SIGUSR1, file=fd, all_threads=True)


def _die_with_parent(parent_pid: int) -> None:
    """A parent killed outright cannot stop its workers, and a hung worker would live on: ask the kernel."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)
