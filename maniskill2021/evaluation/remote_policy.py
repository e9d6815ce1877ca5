"""The env side's handle on the entry's process: a policy whose `reset` and `act` are answered over the socket.

`act(obs)` writes the observation into the shared buffer, asks for an action and reads it back as float32 of the
task's shape (channel.parse_action); the time `run_episode` measures around it is the decision time as the env
side sees it, hand-over included. Anything the entry does wrong becomes an `EntryFailure`, which `run_episode`
records as the episode's error: an exception of the entry (its own message and traceback), a malformed answer,
or a process that is gone (a crash). While it waits, the link also watches the supervisor's connection: a
message there (the supervisor gave up on this entry) ends the wait at once.
"""
from __future__ import annotations

import os
import socket
from multiprocessing.connection import wait
from typing import Callable, Optional

from spec2021 import action_layout

from .channel import EntryProtocolError, ObservationBuffer, PeerGone, clip_text, observation_layout, parse_action, receive, send, write_observation

OBS_MODES = ("pointcloud", "rgbd", "state")


class EntryFailure(Exception):
    """The entry failed this request. `error` is the episode's error text, `kind` its error kind."""

    def __init__(self, error: str, kind: str = "error", entry_traceback: Optional[str] = None):
        super().__init__(error)
        self.error, self.kind, self.entry_traceback = error, kind, entry_traceback


class RemotePolicy:
    def __init__(self, sock: socket.socket, interrupt=None, on_stage: Optional[Callable[[str], None]] = None):
        self.sock = sock
        self.interrupt = interrupt  # a connection whose readiness means: stop waiting for the entry
        self.on_stage = on_stage or (lambda stage: None)
        self.buffer = ObservationBuffer()
        self.buffer_shared = 0
        self.seq = 0
        self.obs_mode = None
        self.dim = None
        self.lost = False    # the entry's process is gone
        self.broken = False  # it answered out of protocol: its process is retired

    @property
    def usable(self) -> bool:
        return not (self.lost or self.broken)

    def load(self, env_id: str, config: dict) -> "RemotePolicy":
        self.on_stage("init")
        header = self._request({"kind": "init", "env_name": env_id, "policy": config["policy"],
                                "solution_dir": config.get("solution_dir")}, "ready")
        obs_mode = header.get("obs_mode") or "pointcloud"
        if obs_mode not in OBS_MODES:
            raise EntryFailure(f"ValueError: obs_mode must be one of {list(OBS_MODES)}, got {obs_mode!r}")
        self.obs_mode, self.dim = obs_mode, action_layout(env_id).dim
        self.on_stage("setup")
        return self

    def reset(self) -> None:
        self._request({"kind": "reset"}, "ok")

    def act(self, obs):
        layout, size = observation_layout(obs)
        if size > self.buffer.size:
            self.buffer.grow(size + size // 4)
        if self.buffer.size != self.buffer_shared:
            reader = self.buffer.reader_fd()
            try:
                self._send({"kind": "buffer", "size": self.buffer.size}, fds=(reader,))
            finally:
                os.close(reader)
            self.buffer_shared = self.buffer.size
        write_observation(self.buffer.view, layout, obs)
        self.seq += 1
        self._send({"kind": "act", "seq": self.seq, "obs": layout})
        header, payload = self._answer("action")
        try:
            return parse_action(header, payload, self.seq, self.dim)
        except EntryProtocolError as err:
            self.broken = True
            raise EntryFailure(f"EntryProtocolError: the entry sent {err}") from None

    @property
    def status(self) -> dict:
        if not self.usable:
            return {}
        try:
            header = self._request({"kind": "status"}, "status")
        except EntryFailure:
            return {}
        names = header.get("numpy_removed_names")
        names = [clip_text(n, 500) for n in names[:100] if isinstance(n, str)] if isinstance(names, list) else []
        return dict({key: clip_text(header.get(key), 500) for key in ("subtask", "failure")}, numpy_removed_names=names)

    def close(self) -> None:
        try:
            if self.usable:
                send(self.sock, {"kind": "stop"})
        except (PeerGone, OSError):
            pass
        self.sock.close()
        self.buffer.close()

    # ---- plumbing ----

    def _request(self, header: dict, expect: str) -> dict:
        self.seq += 1
        self._send(dict(header, seq=self.seq))
        answer, _ = self._answer(expect)
        if answer.get("seq") != self.seq:
            self.broken = True
            raise EntryFailure(f"EntryProtocolError: the entry answered request {answer.get('seq')!r} where "
                               f"{self.seq} was asked")
        return answer

    def _send(self, header: dict, fds: tuple = ()) -> None:
        if not self.usable:
            raise EntryFailure("entry died", "crash")
        try:
            send(self.sock, header, fds=fds)
        except (PeerGone, OSError):
            self.lost = True
            raise EntryFailure("entry died", "crash") from None

    def _answer(self, expect: str) -> tuple[dict, bytes]:
        waiting_on = [self.sock] + ([self.interrupt] if self.interrupt is not None else [])
        ready = wait(waiting_on)
        if self.sock not in ready:
            self.lost = True  # the supervisor has ended (or is ending) the entry's process
            raise EntryFailure("entry stopped by the evaluator", "timeout")
        try:
            header, payload, fds = receive(self.sock)
        except PeerGone:
            self.lost = True
            raise EntryFailure("entry died", "crash") from None
        except EntryProtocolError as err:
            self.broken = True
            raise EntryFailure(f"EntryProtocolError: the entry sent {err}") from None
        if header["kind"] == "error":
            raise EntryFailure(clip_text(header.get("error")) or "error (no message)", "error",
                               clip_text(header.get("traceback")))
        if header["kind"] != expect:
            self.broken = True
            raise EntryFailure(f"EntryProtocolError: the entry sent {header['kind']!r} where {expect!r} was asked")
        return header, payload
