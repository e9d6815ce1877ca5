"""Handle styles for cabinet doors and drawers.

Every handle is built on a front panel whose outer face is the plane x = face_x, protruding toward -x (toward
the robot). All pieces are named `handle_*`, which is how task code finds the graspable part of a link.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh_utils import Piece, bounds, box, cylinder

HANDLE_STYLES = ("bar_h", "bar_v", "knob", "edge_pull")
HANDLE_COLOR = "handle"


@dataclass(frozen=True)
class HandleGeometry:
    # A post slimmer than its bar reads as a bar handle and leaves room for the fingers behind the bar.
    post_radius_ratio: float = 0.4
    min_post_radius: float = 0.004
    post_inset_ratio: float = 0.12  # post position from each bar end, as a fraction of the bar length
    knob_post_ratio: float = 0.6  # knob post radius relative to half the cap thickness
    knob_min_diameter: float = 0.03
    knob_max_diameter: float = 0.05
    pull_lip_depth: float = 0.02  # the hook at the end of an edge pull that fingers curl behind
    # Sinking posts/fins this far into the panel avoids a visible seam at the contact.
    embed: float = 0.001


GEOMETRY = HandleGeometry()


def _axis_vector(axis: str) -> np.ndarray:
    return {"y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}[axis]


def _bar_handle(face_x: float, center_yz, spec: dict, along: str) -> list[Piece]:
    """A round bar parallel to the panel held by two posts."""
    radius = spec["thickness"] / 2
    post_radius = max(GEOMETRY.min_post_radius, radius * GEOMETRY.post_radius_ratio)
    bar_x = face_x - spec["protrusion"] + radius
    direction = _axis_vector(along)
    center = np.array([bar_x, *center_yz])
    half = spec["length"] / 2
    pieces = [cylinder("handle_bar", center - half * direction, center + half * direction, radius, HANDLE_COLOR)]
    post_offset = half * (1 - 2 * GEOMETRY.post_inset_ratio)
    for k, sign in enumerate((-1, 1)):
        tip = center + sign * post_offset * direction
        root = tip.copy()
        root[0] = face_x + GEOMETRY.embed
        pieces.append(cylinder(f"handle_post_{k}", root, tip, post_radius, HANDLE_COLOR))
    return pieces


def _knob_handle(face_x: float, center_yz, spec: dict) -> list[Piece]:
    """A round knob: a thin post and a wider cap whose rim the fingers pinch."""
    diameter = float(np.clip(spec["length"], GEOMETRY.knob_min_diameter, GEOMETRY.knob_max_diameter))
    cap_thickness = spec["thickness"]
    post_radius = max(GEOMETRY.min_post_radius, cap_thickness / 2 * GEOMETRY.knob_post_ratio)
    outer_x = face_x - spec["protrusion"]
    cap_inner_x = outer_x + cap_thickness
    y, z = center_yz
    return [
        cylinder("handle_knob", [cap_inner_x, y, z], [outer_x, y, z], diameter / 2, HANDLE_COLOR, segments=20),
        cylinder("handle_knob_post", [face_x + GEOMETRY.embed, y, z], [cap_inner_x, y, z], post_radius, HANDLE_COLOR),
    ]


def _edge_pull(face_x: float, center_yz, spec: dict, along: str, lip_direction: float) -> list[Piece]:
    """An L-profile pull: a fin sticking out of the panel with a lip at its outer end.

    `lip_direction` (+1/-1) says along which cross axis (z for a horizontal pull, y for a vertical one) the lip
    hangs, so it can point away from the panel edge the pull sits on.
    """
    thickness, protrusion, half = spec["thickness"], spec["protrusion"], spec["length"] / 2
    direction = _axis_vector(along)
    cross = _axis_vector("z" if along == "y" else "y")
    center = np.array([0.0, *center_yz])
    fin_lo = center - half * direction - thickness / 2 * cross
    fin_hi = center + half * direction + thickness / 2 * cross
    fin_lo[0], fin_hi[0] = face_x - protrusion, face_x + GEOMETRY.embed
    lip_far = center + lip_direction * (thickness / 2 + GEOMETRY.pull_lip_depth) * cross
    lip_a = center - half * direction
    lip_b = center + half * direction + (lip_far - center)
    lip_lo, lip_hi = np.minimum(lip_a, lip_b), np.maximum(lip_a, lip_b)
    lip_lo[0], lip_hi[0] = face_x - protrusion, face_x - protrusion + thickness
    return [box("handle_pull_fin", fin_lo, fin_hi, HANDLE_COLOR), box("handle_pull_lip", lip_lo, lip_hi, HANDLE_COLOR)]


def handle_pieces(spec: dict, face_x: float, center_yz, along: str, lip_direction: float = -1.0) -> list[Piece]:
    """Handle pieces for `spec` (style, protrusion, thickness, length) centred at (y, z) = center_yz.

    `along` ("y" or "z") is the long axis for bar and edge-pull styles; bar_h/bar_v fix it themselves.
    """
    style = spec["style"]
    if style == "bar_h":
        return _bar_handle(face_x, center_yz, spec, "y")
    if style == "bar_v":
        return _bar_handle(face_x, center_yz, spec, "z")
    if style == "knob":
        return _knob_handle(face_x, center_yz, spec)
    if style == "edge_pull":
        return _edge_pull(face_x, center_yz, spec, along, lip_direction)
    raise ValueError(f"unknown handle style {style!r}; valid: {HANDLE_STYLES}")


def handle_extent(spec: dict, along: str) -> tuple[float, float]:
    """Half extents (along y, along z) of a handle on the panel, used to keep it inside the panel."""
    style = spec["style"]
    half_length = spec["length"] / 2
    if style == "knob":
        radius = float(np.clip(spec["length"], GEOMETRY.knob_min_diameter, GEOMETRY.knob_max_diameter)) / 2
        return radius, radius
    long_axis = {"bar_h": "y", "bar_v": "z"}.get(style, along)
    cross = spec["thickness"] / 2 + (GEOMETRY.pull_lip_depth if style == "edge_pull" else 0.0)
    return (half_length, cross) if long_axis == "y" else (cross, half_length)


def handle_center(pieces: list[Piece]) -> list[float]:
    lo, hi = bounds([p for p in pieces if p.name.startswith("handle")])
    return [round(float(v), 4) for v in (lo + hi) / 2]
