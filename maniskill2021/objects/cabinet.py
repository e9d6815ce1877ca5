"""Procedural cabinets with revolute doors and prismatic drawers (categories cabinet_door / cabinet_drawer).

Frame: the cabinet front faces -x (the robot stands at negative x looking toward +x), +y is the robot's left,
z is up with the lowest point of the carcass at z = 0. The carcass is the root link `base`; every door or
drawer is `link_<k>` on joint `joint_<k>`, numbered bottom to top, then left (+y) to right.

Doors are overlay doors hinged at the back corner of their hinge edge, so they swing outward without
touching the carcass. Hinge sides are named from the robot's point of view:
  * "left"  = hinge on the +y edge; axis (0, 0, -1), so positive qpos swings the free edge toward -x;
  * "right" = hinge on the -y edge; axis (0, 0, +1), same outward swing.
Drawers slide along axis (-1, 0, 0): positive qpos pulls them out toward the robot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import sampling as S
from .generators import Generator, ObjectCategory, register_category
from .handles import HANDLE_COLOR, handle_center, handle_extent, handle_pieces, recess_cutout
from .mesh_utils import Piece, box, cylinder
from .urdf import JointSpec, LinkSpec, ModelSpec

BODY_COLORS = {
    "white": (0.92, 0.92, 0.9, 1.0),
    "oak": (0.72, 0.55, 0.36, 1.0),
    "walnut": (0.45, 0.3, 0.2, 1.0),
    "grey": (0.6, 0.62, 0.64, 1.0),
    "sage": (0.58, 0.66, 0.56, 1.0),
}
HANDLE_COLORS = {"black": (0.08, 0.08, 0.08, 1.0), "steel": (0.72, 0.74, 0.78, 1.0), "brass": (0.78, 0.62, 0.3, 1.0)}
BASE_STYLES = ("none", "plinth", "legs")
HINGE_SIDES = ("left", "right")
DOOR_AXIS = {"left": (0.0, 0.0, -1.0), "right": (0.0, 0.0, 1.0)}
DRAWER_AXIS = (-1.0, 0.0, 0.0)


@dataclass(frozen=True)
class CabinetRanges:
    """Sampling ranges, metres / radians."""

    width: tuple = (0.4, 1.0)
    total_height: tuple = (0.4, 1.2)
    depth: tuple = (0.35, 0.6)
    panel_thickness: tuple = (0.015, 0.022)
    front_thickness: tuple = (0.016, 0.022)
    plinth_height: tuple = (0.04, 0.1)
    leg_height: tuple = (0.06, 0.14)
    leg_radius: tuple = (0.015, 0.022)
    max_shelves: int = 2
    door_upper: tuple = (1.4, 2.0)
    drawer_travel: tuple = (0.6, 0.9)  # fraction of the tray depth
    drawer_side_fraction: tuple = (0.55, 0.85)  # tray wall height / opening height
    handle_protrusion: tuple = (0.03, 0.06)
    handle_thickness: tuple = (0.01, 0.025)
    # Target centre height of door handles above the floor; a little wider than the 0.15-1.1 m wanted in the
    # split because clipping to the door (margins, handle length) pulls the extremes inward.
    handle_height: tuple = (0.1, 1.15)
    door_handle_inset: tuple = (0.03, 0.07)  # free edge to the nearest side of the handle
    door_handle_top_clearance: float = 0.12  # door top above the handle target when sizing the cabinet
    door_weight: tuple = (2.0, 3.5)  # door section height relative to a drawer section in mixed layouts
    drawer_weight: tuple = (0.8, 1.3)
    min_front_height: tuple = (("door", 0.25), ("drawer", 0.1))


HANDLE_LENGTHS = {  # (kind, style) -> sampling range; for knobs this is the cap diameter
    ("door", "bar_h"): (0.08, 0.2), ("door", "bar_v"): (0.1, 0.3),
    ("door", "knob"): (0.03, 0.05), ("door", "edge_pull"): (0.15, 0.4),
    ("drawer", "bar_h"): (0.08, 0.3), ("drawer", "bar_v"): (0.06, 0.12),
    ("drawer", "knob"): (0.03, 0.05), ("drawer", "edge_pull"): (0.15, 0.45),
    # second generation
    ("door", "edge_strip"): (0.2, 0.6), ("door", "lip"): (0.15, 0.4), ("door", "lever"): (0.1, 0.14),
    ("door", "bow"): (0.1, 0.2), ("door", "long_bar"): (0.35, 0.8), ("door", "recessed"): (0.08, 0.14),
    ("drawer", "edge_strip"): (0.2, 0.5), ("drawer", "lip"): (0.15, 0.45), ("drawer", "bow"): (0.08, 0.16),
    ("drawer", "recessed"): (0.08, 0.14),
}


@dataclass(frozen=True)
class CabinetGeometry:
    front_gap: float = 0.003  # between a front and the carcass, and half the gap between two fronts
    tray_clearance: float = 0.006  # drawer tray to carcass opening
    tray_wall: float = 0.01
    shelf_setback: float = 0.02
    plinth_setback: float = 0.04
    plinth_side_inset: float = 0.02
    leg_inset: float = 0.04
    handle_margin: float = 0.03  # handle to panel edge
    edge_pull_edge_offset: float = 0.005  # drawer edge pulls sit just below the top edge


RANGES = CabinetRanges()
GEOM = CabinetGeometry()


@dataclass(frozen=True)
class Furniture:
    """What the second generation of cabinets adds to the first (sizes from real furniture and the 2021 spec)."""

    # Leaf and front mass from their volume: particle board / MDF / solid wood, 450-800 kg/m^3 (the first
    # generation leaves it to SAPIEN's default, 1000 kg/m^3 of collision volume).
    density: tuple = (450.0, 800.0)
    tall_density: tuple = (250.0, 350.0)  # a fridge-like leaf is a hollow shell: its mean density is lower
    # Tall fridge-like doors: a full-height single leaf, thicker, with a long vertical bar or a lever.
    tall_height: tuple = (1.45, 1.9)
    tall_width: tuple = (0.5, 0.75)
    tall_front_thickness: tuple = (0.025, 0.035)
    tall_handle_styles: tuple = ("long_bar", "lever", "edge_strip")
    # Handles that sit near an edge: a door handle this close to the free edge, a drawer handle off-centre.
    near_edge_fraction: float = 0.3
    near_edge_inset: tuple = (0.0, 0.015)
    drawer_off_centre: tuple = (0.6, 0.85)  # handle centre as a fraction of the way to a side edge


FURNITURE = Furniture()

HANDLE_DEPTHS = {  # style -> protrusion range (m) where it differs from RANGES.handle_protrusion
    "edge_strip": (0.01, 0.025), "lip": (0.012, 0.025), "recessed": (0.0, 0.0), "lever": (0.045, 0.07),
    "bow": (0.025, 0.045),
}
HANDLE_THICKNESSES = {  # style -> thickness range (m): strip width, lever / bar diameter, recess height
    "edge_strip": (0.012, 0.02), "lever": (0.016, 0.024), "recessed": (0.03, 0.045), "long_bar": (0.02, 0.032),
}


@dataclass(frozen=True)
class CategoryConfig:
    category: str
    target_kind: str
    train_variations: tuple
    held_out_variations: tuple
    train_handle_styles: tuple
    held_out_handle_styles: tuple
    generation: int = 1  # 2: the Furniture additions (mass, tall doors, handles near edges, new styles)


DOOR_CONFIG = CategoryConfig("cabinet_door", "door", ("single_left", "single_right", "drawer_over_door"),
                             ("double_door",), ("bar_v", "bar_h", "edge_pull"), ("knob",))
DRAWER_CONFIG = CategoryConfig("cabinet_drawer", "drawer", ("stack_1", "stack_2", "stack_3", "drawers_over_door"),
                               ("stack_4",), ("bar_h", "knob", "bar_v"), ("edge_pull",))
# Test keeps something train never shows: a held-out layout (double doors, 4- and 5-drawer stacks; tall double
# doors are new) and held-out handle styles (knobs and flush pulls on doors; edge pulls and flush pulls on drawers).
DOOR_CONFIG_2 = CategoryConfig("cabinet_door", "door", ("single_left", "single_right", "drawer_over_door", "tall_door"),
                               ("double_door", "tall_double"),
                               ("bar_v", "bar_h", "edge_pull", "edge_strip", "lip", "lever", "bow"), ("knob", "recessed"), 2)
DRAWER_CONFIG_2 = CategoryConfig("cabinet_drawer", "drawer", ("stack_1", "stack_2", "stack_3", "drawers_over_door"),
                                 ("stack_4", "stack_5"), ("bar_h", "knob", "bar_v", "lip", "edge_strip", "bow"),
                                 ("edge_pull", "recessed"), 2)
CONFIGS = {c.category: c for c in (DOOR_CONFIG, DRAWER_CONFIG)}
CONFIGS_BY_GENERATION = {1: CONFIGS, 2: {c.category: c for c in (DOOR_CONFIG_2, DRAWER_CONFIG_2)}}
# Every third test object gets a held-out handle style on its first target so the split surely contains it.
HELD_OUT_STYLE_PERIOD = 3
GOLDEN_FRACTION = 0.6180339887
HANDLE_HEIGHT_JITTER = 0.1


# --------------------------------------------------------------------------------------------- sampling


def _sample_handle(rng, kind: str, style: str) -> dict:
    return {
        "style": style,
        "protrusion": S.uniform(rng, *HANDLE_DEPTHS.get(style, RANGES.handle_protrusion)),
        "thickness": S.uniform(rng, *HANDLE_THICKNESSES.get(style, RANGES.handle_thickness)),
        "length": S.uniform(rng, *HANDLE_LENGTHS[(kind, style)]),
    }


def _sample_furniture_front(rng, front: dict, tall: bool = False) -> dict:
    """The second generation's additions to a door or drawer, drawn after the first generation's values so a
    first-generation record never sees them."""
    front["density"] = S.uniform(rng, *(FURNITURE.tall_density if tall else FURNITURE.density))
    near_edge = bool(rng.uniform() < FURNITURE.near_edge_fraction)
    if front["kind"] == "door" and near_edge:
        front["handle_inset"] = S.uniform(rng, *FURNITURE.near_edge_inset)
    if front["kind"] == "drawer":
        front["handle_offset"] = S.uniform(rng, *FURNITURE.drawer_off_centre) * S.choice(rng, (-1, 1)) if near_edge else 0.0
    return front


def _sample_door(rng, hinge_side: str, handle: dict, handle_height: float, generation: int = 1,
                 tall: bool = False) -> dict:
    door = {
        "kind": "door",
        "hinge_side": hinge_side,
        "upper": S.uniform(rng, *RANGES.door_upper),
        "handle": handle,
        "handle_height": handle_height,
        "handle_inset": S.uniform(rng, *RANGES.door_handle_inset),
    }
    return _sample_furniture_front(rng, door, tall) if generation >= 2 else door


def _sample_drawer(rng, handle: dict, generation: int = 1) -> dict:
    drawer = {
        "kind": "drawer",
        "travel": S.uniform(rng, *RANGES.drawer_travel),
        "side_fraction": S.uniform(rng, *RANGES.drawer_side_fraction),
        "handle": handle,
    }
    return _sample_furniture_front(rng, drawer) if generation >= 2 else drawer


def _section_layout(variation: str, rng) -> list[tuple[str, list[str]]]:
    """Bottom-to-top list of (section kind, hinge sides of its doors) for a variation."""
    side = S.choice(rng, HINGE_SIDES)
    layouts = {
        "single_left": [("door", ["left"])],
        "single_right": [("door", ["right"])],
        "double_door": [("door", ["left", "right"])],
        "drawer_over_door": [("door", [side]), ("drawer", [])],
        "drawers_over_door": [("door", [side])] + [("drawer", [])] * S.integer(rng, 1, 2),
        "tall_door": [("door", [side])],
        "tall_double": [("door", ["left", "right"])],
    }
    if variation.startswith("stack_"):
        return [("drawer", [])] * int(variation.split("_")[1])
    if variation not in layouts:
        raise ValueError(f"unknown cabinet variation {variation!r}")
    return layouts[variation]


def _door_handle_height(rng, index: int) -> float:
    """Handle target height, spread over the whole range by a golden-ratio sequence over the split index.

    Independent draws left small splits without low (or high) handles; the sequence covers the range evenly
    for any split size while the jitter keeps neighbouring models from repeating a pattern.
    """
    spread = (index * GOLDEN_FRACTION) % 1.0 * (1 - HANDLE_HEIGHT_JITTER)
    fraction = spread + S.uniform(rng, 0.0, HANDLE_HEIGHT_JITTER)
    low, high = RANGES.handle_height
    return round(low + (high - low) * fraction, S.PARAM_DECIMALS)


def is_tall(variation: str) -> bool:
    return variation.startswith("tall_")


def _sample_sections(rng, variation: str, handle_for, index: int, generation: int = 1) -> list[dict]:
    layout = _section_layout(variation, rng)
    # Section weights only matter when door and drawer sections share the height.
    mixed = len({kind for kind, _ in layout}) > 1
    sections = []
    for kind, sides in layout:
        if kind == "door":
            weight = S.uniform(rng, *RANGES.door_weight) if mixed else 1.0
            # The doors of a pair carry their handles at the same height, as real cabinets do.
            handle_height = _door_handle_height(rng, index)
            if is_tall(variation):  # a fridge handle sits at hand height, whatever the split's spread
                handle_height = S.uniform(rng, 0.9, 1.15)
            fronts = [_sample_door(rng, s, handle_for(kind), handle_height, generation, is_tall(variation)) for s in sides]
            sections.append({"kind": kind, "weight": weight, "shelves": S.integer(rng, 0, RANGES.max_shelves),
                             "fronts": fronts})
        else:
            weight = S.uniform(rng, *RANGES.drawer_weight)
            sections.append({"kind": kind, "weight": weight, "fronts": [_sample_drawer(rng, handle_for(kind), generation)]})
    return sections


def _sample_base(rng) -> dict:
    style = S.choice(rng, BASE_STYLES)
    height_range = {"plinth": RANGES.plinth_height, "legs": RANGES.leg_height}.get(style)
    height = S.uniform(rng, *height_range) if height_range else 0.0
    return {"style": style, "height": height, "leg_radius": S.uniform(rng, *RANGES.leg_radius)}


def _min_total_height(sections: list[dict], base_height: float, thickness: float) -> float:
    minimum = dict(RANGES.min_front_height)
    total_weight = sum(s["weight"] for s in sections)
    # Each section gets interior height in proportion to its weight; the tightest one sets the minimum.
    interior = max(minimum[s["kind"]] * total_weight / s["weight"] for s in sections)
    return base_height + thickness * (len(sections) + 1) + interior


def _door_handle_fit_height(sections: list[dict], base_height: float, thickness: float, target_kind: str) -> float:
    """Smallest total height that puts every target door's top above its handle's target height.

    Without this, tall handle targets on short cabinets would all clip to the door top and the split's handle
    heights would bunch up low.
    """
    total_weight = sum(s["weight"] for s in sections)
    needed, weight_below = 0.0, 0.0
    for i, section in enumerate(sections):
        weight_below += section["weight"]
        if section["kind"] != "door" or target_kind != "door":
            continue
        for front in section["fronts"]:
            door_top = front["handle_height"] + RANGES.door_handle_top_clearance
            interior = (door_top - base_height - thickness * (i + 1)) * total_weight / weight_below
            needed = max(needed, base_height + thickness * (len(sections) + 1) + interior)
    return needed


def _handle_picker(rng, config: CategoryConfig, split: str, index: int, variation: str = ""):
    """kind -> handle spec, drawn once per kind so all doors (or all drawers) of a cabinet match."""
    pool = config.train_handle_styles + (config.held_out_handle_styles if split == "test" else ())
    if is_tall(variation):
        pool = FURNITURE.tall_handle_styles
    force_held_out = split == "test" and index % HELD_OUT_STYLE_PERIOD == 0 and not is_tall(variation)
    chosen = {}

    def pick(kind: str) -> dict:
        if kind not in chosen:
            held_out = force_held_out and kind == config.target_kind
            options = config.held_out_handle_styles if held_out else pool
            if held_out and config.generation >= 2:  # every held-out style in turn, so a short split has each
                options = options[(index // HELD_OUT_STYLE_PERIOD) % len(options):][:1]
            # a door's lever is no drawer's handle: each kind draws from the styles it has
            style = S.choice(rng, [style for style in options if (kind, style) in HANDLE_LENGTHS])
            chosen[kind] = _sample_handle(rng, kind, style)
        return chosen[kind]

    return pick


def sample_params(category: str, rng: np.random.Generator, variation: str, split: str, index: int,
                  generation: int = 1) -> dict:
    config = CONFIGS_BY_GENERATION[generation][category]
    base = _sample_base(rng)
    thickness = S.uniform(rng, *RANGES.panel_thickness)
    picker = _handle_picker(rng, config, split, index, variation)
    sections = _sample_sections(rng, variation, picker, index, generation)
    tall = is_tall(variation)
    heights = FURNITURE.tall_height if tall else RANGES.total_height
    low = max(heights[0], _min_total_height(sections, base["height"], thickness),
              min(heights[1], _door_handle_fit_height(sections, base["height"], thickness, config.target_kind)))
    return {
        "width": S.uniform(rng, *(FURNITURE.tall_width if tall else RANGES.width)),
        "depth": S.uniform(rng, *RANGES.depth),
        "total_height": S.uniform(rng, low, max(low, heights[1])),
        "panel_thickness": thickness,
        "front_thickness": S.uniform(rng, *(FURNITURE.tall_front_thickness if tall else RANGES.front_thickness)),
        "base": base,
        "colors": {"body": S.choice(rng, BODY_COLORS), "front": S.choice(rng, BODY_COLORS),
                   "handle": S.choice(rng, HANDLE_COLORS)},
        "sections": sections,
        **({"generation": generation} if generation >= 2 else {}),
    }


# --------------------------------------------------------------------------------------------- building


@dataclass(frozen=True)
class Frame:
    """Shared dimensions of one cabinet, derived from its params."""

    width: float
    depth: float
    height: float
    thickness: float
    front_thickness: float
    base_height: float

    @property
    def front_x(self) -> float:
        return -self.depth / 2

    @property
    def panel_back_x(self) -> float:
        return self.front_x - GEOM.front_gap

    @property
    def panel_face_x(self) -> float:
        return self.panel_back_x - self.front_thickness


def _frame(params: dict) -> Frame:
    return Frame(params["width"], params["depth"], params["total_height"], params["panel_thickness"],
                 params["front_thickness"], params["base"]["height"])


def _section_bounds(frame: Frame, sections: list[dict]) -> list[tuple[float, float]]:
    """Interior (bottom, top) of each section; dividers of panel thickness separate them."""
    bottom, top, t = frame.base_height + frame.thickness, frame.height - frame.thickness, frame.thickness
    available = top - bottom - t * (len(sections) - 1)
    total_weight = sum(s["weight"] for s in sections)
    bounds, z = [], bottom
    for section in sections:
        height = available * section["weight"] / total_weight
        bounds.append((z, z + height))
        z += height + t
    return bounds


def _front_z_range(frame: Frame, bounds, i: int) -> tuple[float, float]:
    # Fronts overlay the carcass: they reach the mid-plane of the dividers (or the carcass edge) minus a gap.
    half_t = frame.thickness / 2
    low = frame.base_height if i == 0 else bounds[i][0] - half_t
    high = frame.height if i == len(bounds) - 1 else bounds[i][1] + half_t
    return low + GEOM.front_gap, high - GEOM.front_gap


def _carcass_pieces(frame: Frame, sections: list[dict], bounds) -> list[Piece]:
    w, d, t, z0, z1 = frame.width / 2, frame.depth / 2, frame.thickness, frame.base_height, frame.height
    pieces = [
        box("carcass_bottom", [-d, -w + t, z0], [d - t, w - t, z0 + t], "body"),
        box("carcass_top", [-d, -w + t, z1 - t], [d - t, w - t, z1], "body"),
        box("carcass_side_left", [-d, w - t, z0], [d, w, z1], "body"),
        box("carcass_side_right", [-d, -w, z0], [d, -w + t, z1], "body"),
        box("carcass_back", [d - t, -w + t, z0], [d, w - t, z1], "body"),
    ]
    for k, (_, top) in enumerate(bounds[:-1]):
        pieces.append(box(f"carcass_divider_{k}", [-d, -w + t, top], [d - t, w - t, top + t], "body"))
    shelf_index = 0
    for section, (low, high) in zip(sections, bounds):
        count = section.get("shelves", 0)
        for j in range(count):
            z = low + (j + 1) * (high - low) / (count + 1)
            pieces.append(box(f"carcass_shelf_{shelf_index}", [-d + GEOM.shelf_setback, -w + t, z - t / 2],
                              [d - t, w - t, z + t / 2], "body"))
            shelf_index += 1
    return pieces


def _base_pieces(frame: Frame, base: dict) -> list[Piece]:
    w, d, h = frame.width / 2, frame.depth / 2, base["height"]
    if base["style"] == "plinth":
        return [box("carcass_plinth", [-d + GEOM.plinth_setback, -w + GEOM.plinth_side_inset, 0.0],
                    [d - GEOM.plinth_side_inset, w - GEOM.plinth_side_inset, h], "body")]
    if base["style"] == "legs":
        inset = GEOM.leg_inset
        corners = [(x, y) for x in (-d + inset, d - inset) for y in (-w + inset, w - inset)]
        return [cylinder(f"carcass_leg_{k}", [x, y, 0.0], [x, y, h], base["leg_radius"], HANDLE_COLOR)
                for k, (x, y) in enumerate(corners)]
    return []


def _fit_handle(spec: dict, span: float, axis_is_long: bool) -> dict:
    """Shorten a handle that would not fit inside the panel with a margin on both ends."""
    if not axis_is_long:
        return spec
    return {**spec, "length": min(spec["length"], span - 2 * GEOM.handle_margin)}


def _panel(name: str, frame: Frame, y_range, z_range, spec: dict, center_yz, along: str) -> list[Piece]:
    """A front panel; around a recessed pull it is four boxes framing the pull's hole."""
    (y_low, y_high), (z_low, z_high) = y_range, z_range
    face, back = frame.panel_face_x, frame.panel_back_x
    if spec["style"] != "recessed":
        return [box(name, [face, y_low, z_low], [back, y_high, z_high], "front")]
    (y0, z0), (y1, z1) = recess_cutout(spec, center_yz, along)
    return [
        box(f"{name}_below", [face, y_low, z_low], [back, y_high, z0], "front"),
        box(f"{name}_above", [face, y_low, z1], [back, y_high, z_high], "front"),
        box(f"{name}_right", [face, y_low, z0], [back, y0, z1], "front"),
        box(f"{name}_left", [face, y1, z0], [back, y_high, z1], "front"),
    ]


LONG_ALONG_Z = ("bar_v", "edge_pull", "edge_strip", "lip", "long_bar", "bow", "recessed")  # on doors


def _door_link(frame: Frame, front: dict, y_range, z_range) -> tuple[LinkSpec, JointSpec, dict]:
    hinge = front["hinge_side"]
    y_low, y_high = y_range
    hinge_y, free_y, inward = (y_high, y_low, 1.0) if hinge == "left" else (y_low, y_high, -1.0)
    z_low, z_high = z_range
    origin = (frame.panel_back_x, hinge_y, (z_low + z_high) / 2)
    spec = front["handle"]
    spec = _fit_handle(spec, z_high - z_low, spec["style"] in LONG_ALONG_Z)
    spec = _fit_handle(spec, (y_high - y_low) / 2, spec["style"] in ("bar_h", "lever"))
    half_y, half_z = handle_extent(spec, along="z")
    y = free_y + inward * (front["handle_inset"] + half_y)
    z = S.clip(front["handle_height"], z_low + half_z + GEOM.handle_margin, z_high - half_z - GEOM.handle_margin)
    panel = _panel("door_panel", frame, y_range, z_range, spec, (y, z), "z")
    handle = handle_pieces(spec, frame.panel_face_x, (y, z), along="z", lip_direction=inward,
                           panel_back_x=frame.panel_back_x)
    link = LinkSpec("", origin, panel + handle, front.get("density"))
    joint = JointSpec("", "revolute", "base", "", DOOR_AXIS[hinge], 0.0, front["upper"])
    return link, joint, {"type": "revolute", "hinge_side": hinge, "handle_style": spec["style"]}


def _drawer_link(frame: Frame, front: dict, y_range, z_range, opening) -> tuple[LinkSpec, JointSpec, dict]:
    y_low, y_high = y_range
    z_low, z_high = z_range
    origin = (frame.front_x, (y_low + y_high) / 2, (z_low + z_high) / 2)
    c, wall = GEOM.tray_clearance, GEOM.tray_wall
    t, half_w = frame.thickness, frame.width / 2
    tx0, tx1 = frame.panel_back_x, frame.depth / 2 - t - c
    ty0, ty1 = -half_w + t + c, half_w - t - c
    tz0 = opening[0] + c
    tz1 = tz0 + (opening[1] - opening[0] - 2 * c) * front["side_fraction"]
    spec = front["handle"]
    spec = _fit_handle(spec, y_high - y_low, spec["style"] in ("bar_h", "edge_pull", "lip", "edge_strip", "bow", "recessed"))
    spec = _fit_handle(spec, z_high - z_low, spec["style"] == "bar_v")
    y, z = origin[1], origin[2]
    if front.get("handle_offset"):  # off-centre toward a side edge, the handle kept inside the front
        half_y, _ = handle_extent(spec, along="y")
        room = max((y_high - y_low) / 2 - half_y - GEOM.handle_margin, 0.0)
        y += front["handle_offset"] * room
    if spec["style"] in ("edge_pull", "lip", "edge_strip"):
        z = z_high - spec["thickness"] / 2 - GEOM.edge_pull_edge_offset
    pieces = _panel("drawer_front", frame, y_range, z_range, spec, (y, z), "y") + [
        box("drawer_bottom", [tx0, ty0, tz0], [tx1, ty1, tz0 + wall], "body"),
        box("drawer_side_left", [tx0, ty1 - wall, tz0], [tx1, ty1, tz1], "body"),
        box("drawer_side_right", [tx0, ty0, tz0], [tx1, ty0 + wall, tz1], "body"),
        box("drawer_back", [tx1 - wall, ty0, tz0], [tx1, ty1, tz1], "body"),
    ]
    handle = handle_pieces(spec, frame.panel_face_x, (y, z), along="y", lip_direction=-1.0,
                           panel_back_x=frame.panel_back_x)
    link = LinkSpec("", origin, pieces + handle, front.get("density"))
    joint = JointSpec("", "prismatic", "base", "", DRAWER_AXIS, 0.0, round(front["travel"] * (tx1 - tx0), 4))
    return link, joint, {"type": "prismatic", "hinge_side": None, "handle_style": spec["style"]}


def _front_y_ranges(frame: Frame, fronts: list[dict]) -> list[tuple[float, float]]:
    half, gap = frame.width / 2, GEOM.front_gap
    if len(fronts) == 1:
        return [(-half + gap, half - gap)]
    # Two doors share the width; the left-hinged one takes the robot's left (+y) half.
    halves = {"left": (gap, half - gap), "right": (-half + gap, -gap)}
    return [halves[f["hinge_side"]] for f in fronts]


def build(category: str, model_id: str, params: dict) -> tuple[ModelSpec, dict]:
    """ModelSpec and the category-specific part of the info entry."""
    config = CONFIGS[category]
    frame = _frame(params)
    sections = params["sections"]
    bounds = _section_bounds(frame, sections)
    carcass = _carcass_pieces(frame, sections, bounds) + _base_pieces(frame, params["base"])
    links, joints = [LinkSpec("base", (0.0, 0.0, 0.0), carcass)], []
    targets, others = [], []
    for i, section in enumerate(sections):
        z_range = _front_z_range(frame, bounds, i)
        for front, y_range in zip(section["fronts"], _front_y_ranges(frame, section["fronts"])):
            if front["kind"] == "door":
                link, joint, entry = _door_link(frame, front, y_range, z_range)
            else:
                link, joint, entry = _drawer_link(frame, front, y_range, z_range, bounds[i])
            k = len(joints)
            link.name, joint.name, joint.child = f"link_{k}", f"joint_{k}", f"link_{k}"
            links.append(link)
            joints.append(joint)
            entry = {"link": link.name, "joint": joint.name, **entry,
                     "handle_center": handle_center(link.pieces),
                     "handle_visuals": [p.name for p in link.pieces if p.name.startswith("handle")]}
            (targets if front["kind"] == config.target_kind else others).append(entry)
    colors = {"body": BODY_COLORS[params["colors"]["body"]], "front": BODY_COLORS[params["colors"]["front"]],
              HANDLE_COLOR: HANDLE_COLORS[params["colors"]["handle"]]}
    spec = ModelSpec(model_id, colors, links, joints)
    low, high = spec.bounds()
    info = {"generation": params.get("generation", 1), "num_target_links": len(targets), "target_links": targets,
            "other_links": others,
            "bbox": {"min": [round(float(v), 4) for v in low], "max": [round(float(v), 4) for v in high]}}
    return spec, info


def _generator(config: CategoryConfig, prefix: str) -> Generator:
    return Generator(
        config.category, prefix, config.train_variations, config.held_out_variations, config.held_out_handle_styles,
        lambda rng, variation, split, index: sample_params(config.category, rng, variation, split, index, config.generation),
        lambda model_id, params: build(config.category, model_id, params))


register_category(ObjectCategory("cabinet_door", 1, {1: _generator(DOOR_CONFIG, "door"), 2: _generator(DOOR_CONFIG_2, "door2")},
                                 "partnet_mobility_cabinet"))
register_category(ObjectCategory("cabinet_drawer", 2, {1: _generator(DRAWER_CONFIG, "drawer"),
                                                       2: _generator(DRAWER_CONFIG_2, "drawer2")},
                                 "partnet_mobility_cabinet"))
