"""The 2021 arm: mesh-derived link masses read back from the simulator, and passive-force gravity compensation."""
import re
from pathlib import Path

import numpy as np
import pytest

import maniskill2021
from maniskill2021.robots import ARM_DYNAMICS, agent_class
from maniskill2021.robots.assets import inertials_2021, patched_urdf

SPEC = Path(__file__).resolve().parents[1] / "docs" / "spec_2021.md"
MASS_TOLERANCE = 0.05


def spec_arm_masses() -> dict[str, tuple[float, float]]:
    """link -> (2021 kg, mani-skill 3.0.1 kg) from the table in docs/spec_2021.md §2.1."""
    text = SPEC.read_text()
    table = text.split("<!-- arm masses:", 1)[1].split("\n\n", 1)[0]
    rows = re.findall(r"^\s*\|\s*(link\d|hand)\s*\|\s*([\d.]+)\s*\|\s*([\d.]+)\s*\|", table, re.M)
    assert len(rows) == 9, f"the arm mass table in {SPEC.name} has {len(rows)} rows, expected 9"
    return {name: (float(m2021), float(ms3)) for name, m2021, ms3 in rows}


def simulated_masses(env, side: str = "right") -> dict[str, float]:
    links = env.unwrapped.agent.robot.links_map
    return {name: float(links[f"{side}_panda_{name}"]._objs[0].mass) for name in spec_arm_masses()}


@pytest.fixture(scope="module")
def dual_arm_env():
    env = maniskill2021.make("MoveBucket-v0", obs_mode="state")
    env.reset(seed=1)
    yield env
    env.close()


@pytest.mark.parametrize("side", ["right", "left"])
def test_link_masses_from_the_simulator_match_the_2021_table(dual_arm_env, side):
    expected = {name: m2021 for name, (m2021, _) in spec_arm_masses().items()}
    got = simulated_masses(dual_arm_env, side)
    off = {n: (round(got[n], 3), expected[n]) for n in expected if abs(got[n] - expected[n]) > MASS_TOLERANCE * expected[n]}
    assert not off, f"{side} arm links off the 2021 masses by more than 5% (simulated, 2021): {off}"


def test_mani_skill3_arm_keeps_the_datasheet_masses_and_gravity_off():
    env = maniskill2021.make("OpenCabinetDrawer-v0", obs_mode="state", arm_dynamics="mani_skill3")
    try:
        env.reset(seed=1)
        got = simulated_masses(env)
        assert got["link1"] == pytest.approx(spec_arm_masses()["link1"][1], rel=MASS_TOLERANCE)
        assert got["link2"] == pytest.approx(spec_arm_masses()["link2"][1], rel=MASS_TOLERANCE)
        assert all(link.disable_gravity for link in env.unwrapped.agent.px.links)
    finally:
        env.close()


def test_2021_arm_feels_gravity_and_the_passive_force_holds_it(dual_arm_env):
    agent = dual_arm_env.unwrapped.agent
    assert not any(link.disable_gravity for link in agent.px.links)
    hands = lambda: np.stack([h.entity_pose.p for h in agent.hand_links])  # noqa: E731
    still = np.zeros(22, dtype=np.float32)
    for _ in range(10):  # MoveBucket's reset settles the scene uncompensated, as 2021's did: the lift sinks ~1 cm
        dual_arm_env.step(still)
    start = hands()
    for _ in range(10):  # half a second with every command zero
        dual_arm_env.step(still)
    assert np.abs(hands() - start).max() < 1e-3, "the hands sag: gravity is on but not compensated"
    assert np.abs(agent.px.get_qf()).max() > 1.0, "no passive force was applied"


def test_inertials_2021_strips_the_panda_links_and_weighs_link8():
    text = patched_urdf(1, inertials="mani_skill3").read_text()
    patched = inertials_2021(text)
    link1 = re.search(r'<link name="right_panda_link1">.*?</link>', patched, re.S).group(0)
    body = re.search(r'<link name="body_link">.*?</link>', patched, re.S).group(0)
    assert "<inertial>" not in link1 and "<inertial>" in body
    assert re.search(r'<link name="right_panda_link8"><inertial><mass value="0.1"/>', patched)


def test_unknown_arm_dynamics_is_a_clear_error():
    with pytest.raises(ValueError, match=r"arm_dynamics must be one of .*'2021'"):
        agent_class(1, True, "2022")
    with pytest.raises(ValueError, match="inertials must be one of"):
        patched_urdf(1, inertials="datasheet")
    assert ARM_DYNAMICS[0] == "2021"
