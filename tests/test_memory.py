"""Switching objects rebuilds the scene; 100 such resets must not grow memory without bound."""

import pytest

import maniskill2021

pytestmark = pytest.mark.slow  # episodes in the simulator or in subprocesses: `make test` only


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


@pytest.mark.long
def test_memory_bounded_over_100_object_switching_resets():
    env = maniskill2021.make("OpenCabinetDrawer-v0", obs_mode="pointcloud")
    try:
        ids = env.unwrapped.model_ids
        samples = []
        for i in range(100):
            env.reset(seed=i, options={"model_id": ids[i % len(ids)]})
            if i in (19, 99):
                samples.append(rss_mb())
        growth = samples[1] - samples[0]
        assert growth < 150, f"RSS grew {growth:.0f} MB between reset 20 and reset 100"
    finally:
        env.close()
