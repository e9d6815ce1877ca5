"""MJCF furniture -> the kit's PartNet-Mobility layout (maniskill2021/objects/mjcf.py, tools/make_real_objects.py), on
hand-written MuJoCo models: joints turned to start at their lower limit, handle parts found and named, artist meshes
split, the model turned to face the robot, bad models refused; and a converted model loads as objects="devset"."""
import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from maniskill2021.objects import mjcf  # noqa: E402
from maniskill2021.objects.urdf import URDF_NAME, model_files, write_files  # noqa: E402

# A cabinet whose front faces -y (as MuJoCo kitchens have it), one door hinged on its -x edge that opens to negative
# angles, a bar handle: the named bar and two unnamed posts that touch it.
DOOR_CABINET = """
<mujoco><worldbody><body name="object">
  <geom type="box" pos="0 0 0" size="0.3 0.25 0.4" rgba="0.6 0.4 0.3 1"/>
  <body name="door" pos="-0.3 -0.27 0">
    <joint name="hinge" type="hinge" axis="0 0 1" range="-1.6 0"/>
    <geom name="leaf" type="box" pos="0.3 0 0" size="0.3 0.01 0.4" rgba="0.9 0.9 0.9 1"/>
    <geom name="bar_handle" type="cylinder" pos="0.52 -0.06 0" size="0.012 0.12"/>
    <geom type="box" pos="0.52 -0.035 0.1" size="0.008 0.025 0.008"/>
    <geom type="box" pos="0.52 -0.035 -0.1" size="0.008 0.025 0.008"/>
  </body>
</body></worldbody></mujoco>"""

DRAWER_CABINET = """
<mujoco><worldbody><body name="object">
  <geom type="box" pos="0 0 -0.2" size="0.3 0.3 0.01"/>
  <body name="drawer">
    <joint name="slide" type="slide" axis="0 -1 0" range="-2 0"/>
    <geom name="front" type="box" pos="0 -0.31 0" size="0.28 0.01 0.15"/>
    <geom name="bottom" type="box" pos="0 0 -0.14" size="0.27 0.28 0.01"/>
    <geom name="handle" type="box" pos="0 -0.35 0" size="0.1 0.01 0.01"/>
  </body>
</body></worldbody></mujoco>"""

# An artist's door: a drawn mesh (leaf and handle in one) that only renders, and collision proxies
DRAWN_DOOR = """
<mujoco>
 <asset><mesh name="door_mesh" vertex="{vertices}" face="{faces}"/></asset>
 <worldbody><body name="object">
  <geom type="box" pos="0 0 0" size="0.3 0.25 0.4"/>
  <body name="door" pos="-0.3 -0.27 0">
    <joint name="hinge" type="hinge" axis="0 0 -1" range="0 1.5"/>
    <geom type="mesh" mesh="door_mesh" contype="0" conaffinity="0"/>
    <geom name="leaf_proxy" type="box" pos="0.3 0 0" size="0.3 0.01 0.4"/>
    <geom name="door_handle" type="box" pos="0.5 -0.05 0" size="0.01 0.01 0.1"/>
  </body>
 </body></worldbody></mujoco>"""


def drawn_door_xml() -> str:
    """A leaf box and a handle box (2 cm proud of the leaf) as one non-convex mesh."""
    def box(lo, hi):
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                 [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
        return corners, np.array(faces)
    leaf_v, leaf_f = box((0.0, -0.01, -0.4), (0.6, 0.01, 0.4))
    grip_v, grip_f = box((0.49, -0.06, -0.1), (0.51, -0.04, 0.1))
    vertices = np.concatenate([leaf_v, grip_v])
    faces = np.concatenate([leaf_f, grip_f + len(leaf_v)])
    return DRAWN_DOOR.format(vertices=" ".join(f"{v:.4f}" for v in vertices.ravel()),
                             faces=" ".join(str(f) for f in faces.ravel()))


def convert(xml: str, **options):
    bodies, geoms = mjcf.read_compiled(mjcf.compile_mjcf(xml=xml))
    return mjcf.articulation_spec("test", bodies, geoms, mjcf.Options(**options))


def pieces_of(spec, link: str, kind: str = "pieces"):
    return getattr(spec.link(link), kind)


def test_a_door_starts_closed_at_its_lower_limit_and_its_handle_faces_the_robot():
    spec, info = convert(DOOR_CABINET)
    (joint,) = spec.joints
    assert (joint.type, joint.lower, joint.upper) == ("revolute", 0.0, pytest.approx(1.6))
    (target,) = info["target_links"]
    assert target["link"] == "door" and target["joint"] == "hinge"
    handle = [p for p in pieces_of(spec, "door") if p.name.startswith("handle")]
    assert len(handle) == 3  # the named bar and both posts that touch it, not the leaf they stand on
    leaf = next(p for p in pieces_of(spec, "door") if p.name.startswith("leaf"))
    # turned so that the handle stands off the leaf toward -x, where the robot is
    assert np.mean(np.concatenate([p.vertices for p in handle])[:, 0]) < leaf.vertices[:, 0].min()
    assert target["handle_center"][0] < leaf.vertices[:, 0].min()
    # the mirrored axis opens the door away from the carcass: the free edge moves toward -x
    free_edge = leaf.vertices[np.argmax(np.abs(leaf.vertices[:, 1] - np.asarray(spec.link("door").origin)[1]))]
    arm = free_edge[:2] - np.asarray(spec.link("door").origin)[:2]
    moved = np.cross(np.asarray(joint.axis), np.append(arm, 0.0))
    assert moved[0] < 0


def test_a_drawer_pulls_out_no_further_than_it_is_deep():
    spec, info = convert(DRAWER_CABINET, target_type="prismatic")
    (joint,) = spec.joints
    assert joint.type == "prismatic" and joint.lower == 0.0
    assert joint.upper == pytest.approx(mjcf.SLIDE_TRAVEL_SHARE * 0.60, abs=1e-6)  # its box's depth, not 2 m
    assert info["target_links"][0]["handle_center"][0] < -0.3  # the front faces -x after the turn


def test_an_artist_mesh_is_kept_as_drawn_and_its_handle_triangles_are_named_handle():
    spec, _ = convert(drawn_door_xml())
    door = spec.link("door")
    assert not door.pieces  # a link with drawn meshes: its colliding geoms only collide
    assert {p.name.split("-")[0] for p in door.collision_only} == {"leaf_proxy", "handle"}
    drawn_handle = [p for p in door.visual_only if p.name.startswith("handle")]
    drawn_rest = [p for p in door.visual_only if not p.name.startswith("handle")]
    assert len(drawn_handle) == 1 and len(drawn_rest) == 1
    assert len(drawn_handle[0].faces) == 12 and len(drawn_rest[0].faces) == 12  # the grip's box, the leaf's box
    files = model_files(spec)
    urdf = files[URDF_NAME]
    assert urdf.count("<visual") == 2 + 1 and urdf.count("<collision") == 2 + 1  # door: 2 drawn, 2 proxies; base: 1


def test_a_joint_whose_closed_position_is_not_a_limit_is_refused_unless_frozen():
    latch = DOOR_CABINET.replace('<geom name="leaf"', '<body name="latch" pos="0.5 -0.02 0"><joint name="latch" '
                                 'type="hinge" axis="0 1 0" range="-1 1"/><geom name="latch_bolt" type="box" '
                                 'size="0.02 0.01 0.01"/></body><geom name="leaf"')
    with pytest.raises(ValueError, match="0 lies inside its range"):
        convert(latch)
    spec, _ = convert(latch, frozen_joints=("latch",))
    assert [j.name for j in spec.joints] == ["hinge"]
    assert any(p.name.startswith("latch_bolt") for p in pieces_of(spec, "door"))


def test_a_model_without_a_handled_part_is_refused():
    with pytest.raises(ValueError, match="no revolute part with a handle"):
        convert(DOOR_CABINET.replace("bar_handle", "bar"))
    with pytest.raises(ValueError, match="no prismatic part"):
        convert(DOOR_CABINET, target_type="prismatic")


def test_scaled_variant_is_larger_and_keeps_its_joint_range():
    small, _ = convert(DOOR_CABINET)
    large, _ = convert(DOOR_CABINET, scale=1.5)
    lo, hi = small.bounds()
    big_lo, big_hi = large.bounds()
    assert np.allclose(big_hi - big_lo, 1.5 * (hi - lo))
    assert large.joints[0].upper == small.joints[0].upper


def test_template_cabinets_get_fronts_and_handles(tmp_path):
    from tools import make_real_objects as tool

    template = tmp_path / "cabinet.xml"
    template.write_text("""<mujoco><worldbody><body><body name="object">
      <geom pos="0 0 0.28" size="0.36 0.3 0.02" type="box" name="top"/>
      <geom pos="0 0 -0.28" size="0.36 0.3 0.02" type="box" name="bottom"/>
      <geom pos="0.38 0 0" size="0.02 0.3 0.3" type="box" name="right"/>
      <geom pos="-0.38 0 0" size="0.02 0.3 0.3" type="box" name="left"/>
      <body name="leftdoor" pos="-0.38 -0.32 0"><joint axis="0 0 1" name="lefthinge" range="-3 0"/></body>
      <body name="rightdoor" pos="0.38 -0.32 0"><joint axis="0 0 1" name="righthinge" range="0 3"/></body>
    </body></body></worldbody></mujoco>""")
    handle = tmp_path / "knob.xml"
    handle.write_text("""<mujoco><worldbody><body><body name="object">
      <geom pos="0 0 0" size="0.02 0.02" quat="0.707 0.707 0 0" type="cylinder" name="handle"/>
    </body></body></worldbody></mujoco>""")
    xml = tool.compose_cabinet(template, handle, {"handle": "knob", "stretch": (1.5, 1.0, 1.0)})
    bodies, geoms = mjcf.read_compiled(mjcf.compile_mjcf(xml=xml))
    spec, info = mjcf.articulation_spec("composed", bodies, geoms, mjcf.Options())
    assert sorted(t["joint"] for t in info["target_links"]) == ["lefthinge", "righthinge"]
    assert all(j.lower == 0.0 and j.upper == pytest.approx(3.0) for j in spec.joints)
    lo, hi = spec.bounds()
    assert hi[1] - lo[1] == pytest.approx(1.5 * 0.8, abs=0.01)  # stretched along the front (after the turn: y)


@pytest.mark.slow
def test_a_converted_model_loads_as_devset_and_its_handle_is_masked(tmp_path, monkeypatch):
    import maniskill2021

    spec, info = convert(DOOR_CABINET)
    write_files(model_files(spec), tmp_path / "dataset" / "toy-door")
    (tmp_path / "meta").mkdir()
    entry = {**info, "scale": 1.0, "num_target_links": 1}
    (tmp_path / "meta" / "info_cabinet_door_train.json").write_text(json.dumps({"toy-door": entry}))
    monkeypatch.setenv("MS2021_DEVSET_DIR", str(tmp_path))
    from maniskill2021.objects import partnet

    partnet._meta.cache_clear()
    env = maniskill2021.make("OpenCabinetDoor-v0", objects="devset", model_ids=["toy-door"])
    try:
        obs, reset_info = env.reset(seed=0)
        assert reset_info["model_id"] == "toy-door"
        handle_mask = obs["pointcloud"]["seg"][:, 0]
        assert handle_mask.sum() > 20  # the robot's cameras see the bar as the target's handle
    finally:
        env.close()
