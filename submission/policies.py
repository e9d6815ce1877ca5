"""The policies `UserPolicy` can run, by name: each policy module registers its own (`register_policy`).

A policy is built per env name and answers `reset()`, `act(obs)` and optionally `status`. The HRM registers
"hrm" (submission/hrm), the learned package "ensemble" and one policy per member kind (submission/learned:
a member kind registered with `register_member_kind` becomes the policy that runs only that kind's members).
The evaluator's `--policy`, the probes and the trainer ask this registry; on a miss it imports the modules of
the `submission` package (spec2021.plugins), so the learned half (torch) is imported only when it is asked for.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from spec2021.plugins import failure_note, import_package_modules


@dataclass(frozen=True)
class PolicyKind:
    name: str
    build: Callable[[str], object]  # env name -> a policy object
    summary: str = ""


_policies: dict[str, PolicyKind] = {}


def register_policy(kind: PolicyKind) -> PolicyKind:
    known = _policies.get(kind.name)
    if known is not None and known.build is not kind.build:
        raise ValueError(f"policy {kind.name!r} is already registered")
    _policies[kind.name] = kind
    return kind


def unregister_policy(name: str) -> None:
    _policies.pop(name, None)


def _discover(until=None) -> dict[str, str]:
    return import_package_modules(__package__, recursive=True, until=until)


def policy_kind(name: str) -> PolicyKind:
    if name not in _policies:
        failures = _discover(until=lambda: name in _policies)
        if name not in _policies:
            raise ValueError(f"unknown policy {name!r}; choose one of {policy_names()}{failure_note(failures)}")
    return _policies[name]


def policy_names() -> list[str]:
    _discover()
    return sorted(_policies)
