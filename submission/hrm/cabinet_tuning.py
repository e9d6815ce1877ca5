"""The cabinet plans' numbers: the grasp sequence's, the drawer pull's and the door swing's, each named
(m, m/s, rad, steps; the hand is the right one)."""
from __future__ import annotations

from dataclasses import dataclass

SIDE = "right"


@dataclass(frozen=True)
class GraspTuning:
    """The grasp sequence's numbers (m, rad, steps of 0.05 s)."""
    reach: tuple[float, float, float] = (0.62, -0.78, 0.42)  # comfortable fingertip centre, base frame (z: above lift)
    shoulder_z: float = 0.42
    lift_range: tuple[float, float] = (0.0, 1.5)
    pre_grasp: float = 0.10  # pre-grasp point out along the front normal
    approach_extra: float = 0.04  # while the base drives, the hand waits this much farther out
    approach_max_drop: float = 0.35  # how far below the shoulder the waiting hand may reach for a low handle
    pad_length: float = 0.0195  # the finger pads span [tip, tip + pad_length] along the approach axis
    knob_size: tuple[float, float] = (0.06, 1.4)  # a handle shorter than this and this squat is a knob
    bar_radius: tuple[float, float] = (0.004, 0.03)  # a bar's radius from its thin extent, within these bounds
    pad_clearance: float = 0.002
    depth_range: tuple[float, float] = (-0.006, 0.022)  # grasp depth behind the handle's outer surface
    retry_depths: tuple[float, ...] = (0.0, -0.006, 0.008, 0.0)  # extra insertion per grasp attempt
    max_retries: int = 3
    finger_closed: float = 0.002  # a finger qpos below this means the hand closed on nothing
    slip_finger_fraction: float = 0.75  # while pulling: fingers below this fraction of finger_closed slipped
    creep_speed: float = 0.4  # normalized forward speed while the handle is not yet visible
    creep_steps: int = 30
    approach_tolerance: tuple[float, float, float, float] = (0.02, 0.02, 0.02, 0.04)  # base xy, yaw, lift, arm
    approach_steps: int = 70
    # a base and lift that have moved less than approach_blocked_move (m) in approach_blocked_window steps, at most
    # approach_blocked_gap short of their targets, are held there (a 1.3x microwave's body stops the base 8 cm short,
    # the lift stops 4 cm below a re-aimed grasp's height): the arm reaches the rest
    approach_blocked_window: int = 6
    approach_blocked_move: float = 0.004
    approach_blocked_gap: float = 0.15
    pregrasp_tolerance: tuple[float, float] = (0.012, 0.08)  # position, orientation
    pregrasp_steps: int = 35
    insert_speed: float = 0.35  # m/s, fingertip
    insert_tolerance: float = 0.006
    insert_steps: int = 25
    insert_settle: tuple[float, int, int] = (0.0015, 3, 4)  # stalled: moved < eps for n steps, after m steps
    close_steps: int = 7
    backoff_distance: float = 0.08
    backoff_steps: tuple[int, int] = (3, 12)  # at least, at most
    backoff_tolerance: float = 0.02
    # Flush pulls: handle points behind the front face by more than this mean a pocket, not a handle to close on;
    # the closed fingertips go this far into the pocket, then across behind the lip by half the hole plus hook_reach.
    recess_margin: float = 0.004
    hook_insert: float = 0.009
    hook_reach: float = 0.018
    hook_press: float = 0.03  # while pulling, the hook's target stays this far past the lip: it presses on it
    hook_tolerance: float = 0.004
    # a hole's narrow side leaves the closed fingers a few millimetres and is measured to about a centimetre from
    # the start pose: each retry shifts the insertion across it (along the hook direction)
    hook_retry_offsets: tuple[float, ...] = (0.0, -0.009, 0.009, -0.018)
    hook_steps: int = 15
    # Edge hooks (a door handle the fingers cannot pinch): the closed fingers' centre goes in this far beside the
    # handle's side, or beside the leaf's free edge where the handle runs along it (measured: closer than ~27 mm the
    # closed fingers land on the leaf, whose edge is estimated a few mm inside), then moves edge_hook_travel toward
    # the hinge: blocked after ~13 mm, the rest is the servo's press, which the pads' friction (2 on the fingers,
    # 0.5 on the furniture) turns into the pull along the arc
    edge_hook_side: float = 0.04
    edge_hook_travel: float = 0.03
    edge_hook_depth: tuple[float, float] = (0.004, 0.02)  # m behind the handle's outer surface, at least / at most
    edge_hook_face_clearance: float = 0.003  # beside a handle, the fingertips stop this far off the leaf's face
    edge_hook_edge_reach: float = 0.04  # a handle's side this close to the leaf's free edge: hook the edge itself
    edge_hook_leaf_depth: float = 0.01  # beside the free edge, the fingertips go this far behind the leaf's face
    edge_hook_press: float = 0.05  # while pulling, the target stays this far past the handle's side
    # a handle standing off its face by less than this leaves the pads (19.5 mm long) too little to close on
    pinch_min_standoff: float = 0.012
    max_pinch_width: float = 0.075  # the Panda hand opens to 80 mm: a handle wider than this across cannot be pinched


@dataclass(frozen=True)
class DrawerTuning:
    pull_speed: float = 0.6  # normalized base speed
    pull_ramp: tuple[float, float] = (0.15, 0.05)  # start speed, increase per step
    slip_gap: float = 0.06  # hand moved this much more than the drawer front: the grasp slipped
    stall_window: int = 6
    stall_progress: float = 0.008  # less opening than this over the window: at the limit
    stall_min_opening: float = 0.08
    min_steps: int = 10
    max_steps: int = 90


@dataclass(frozen=True)
class DoorTuning:
    lead: float = 0.15  # rad ahead of the measured angle
    max_lead_distance: float = 0.09  # m along the arc
    slow_from: float = 1.2  # rad: the limit (1.4-2.0 rad) is near, lead less
    slow_lead_factor: float = 0.6
    # rad: past this the leaf is beyond the 2021 doors' limits (1.4-2.0 rad) that the slow phase guards; a leaf
    # that swings on (a 3.0 rad kitchen or wardrobe door) must be open and still 10 steps before the episode ends:
    # past slow_until the lead doubles, up to far_max_lead_distance along the arc (a heavy leaf, 0.45 m, then swings
    # to 2.7 rad by its 190th step; a target farther ahead slowed a wide one, 0.7 m, whose arm reaches it worse)
    slow_until: float = 2.1
    far_lead_factor: float = 2.0
    far_max_lead_distance: float = 0.14
    goal: float = 3.0  # rad: at or beyond any upper limit (kitchen cabinets swing to 3.0); the swing ends when the door stalls at its limit
    goal_margin: float = 0.02
    slip_radius: float = 0.08  # the tip left the hinge circle by this much: the grasp slipped
    # the hinge's depth from the gripped handle's path, once it has moved this far (m): a deeper axis than the leaf
    # at rest suggests by more than hinge_fit_min (a 1.3x microwave's: 9.5 cm behind the face) is taken, up to
    # hinge_fit_max; smaller corrections are noise of the grip
    hinge_fit_travel: float = 0.12
    hinge_fit_min: float = 0.02
    hinge_fit_max: float = 0.15
    stall_window: int = 8
    stall_progress: float = 0.02
    stall_min_angle: float = 1.2
    min_steps: int = 12
    max_steps: int = 130
    base_gain: float = 4.0
    # rad: a gripped hand whose turn lags the leaf's by more than turn_lag_ok pulls on with less lead, none at
    # turn_lag_stop (the base's turn saturates on a wide leaf; a thick bar then turns between the pads and pries them open)
    turn_lag_ok: float = 0.04
    turn_lag_stop: float = 0.12
    plausible_angle: tuple[float, float] = (-0.2, 3.2)  # a measured leaf angle outside this is not trusted
    # sweeping a leaf open from behind once the grasp came off it (SweepLeaf)
    # rad: from this opening on, a lost grasp is followed by the sweep instead of a re-grasp. At 0.4 rad the gap
    # behind the free edge is already wider than the closed hand; measured: a strip door that slipped at 0.46-0.52
    # rad opened on 3 of 4 levels by the sweep against 2 by re-grasping, no door of versions 2 and 3 changed
    sweep_from: float = 0.4
    sweep_radius: float = 0.7  # push this far out along the leaf, as a fraction of its width
    sweep_clearance: float = 0.1  # m: round the free edge this far beyond it and off its front face
    sweep_behind: float = 0.06  # m: off the back face before pushing
    sweep_press: float = 0.02  # m: the push target lies this far inside the leaf
    # rad: the push target's lead along the arc; a push needs no friction cone: at twice the grip's, the tall strip
    # door swept from ~0.5 rad opens on 4 of 4 levels (200-203) by step 179-188, against 2 at 0.15, by step 193-199
    sweep_lead: float = 0.3
    sweep_release_steps: int = 5
    sweep_waypoint_steps: int = 12
    sweep_reached: float = 0.03  # m
    # an edge hook hands the leaf to PushFreeEdge once the leaf is seen open this far (rad; measured on the tall strip
    # door of the development set, levels 200-203: handed over at 0.15 rad the hook had spent 60 steps there, and 3 of
    # 4 levels ran out of time; at 0.03 of the hand's angle 3 of 4 opened, and the fourth's leaf had not moved yet;
    # at 0.03 of the leaf's seen angle 4 of 4, by step 170-185)
    edge_push_from: float = 0.03
    edge_push_lead: float = 0.4  # rad: the pull's and the push's target lead the leaf by this along the edge's path
    edge_pull_below: float = 0.04  # m: the pull's target lies this much deeper than the edge's place ahead
    edge_push_gap_from: float = 0.6  # rad: from here the hand goes into the gap; below, it pulls on the edge's side
    edge_push_clearance: float = 0.06  # m beyond the free edge while going round it and in (the hand is 6 cm thick)
    edge_push_front: float = 0.10  # m in front of the free edge before going in
    edge_push_depth_share: float = 0.5  # into the gap behind the free edge: this share of the edge's depth
    edge_push_press: float = 0.01  # m: the push target lies this far inside the edge's path, toward the hinge
    # rad: the most the leaf's measured angle may move in a step of the pull or push (the hand in front of the leaf
    # spoils the measurement: single readings of 2.3 rad on a leaf at 0.7)
    edge_push_angle_step: float = 0.1
    regrasp_match: float = 0.08  # a re-seen handle this close to the predicted one replaces it
    # a hooked leaf (no grip: the fingers cannot feel it go) measured this far behind the hand has come off the hook
    hook_lag: float = 0.25
    # an edge hook pulls by friction: a smaller lead keeps the pull inside its cone (a 9 cm strip on a version-3 door:
    # at the grip's lead the hook came off in 7 steps, at 0.6 of it at 0.45 rad, at 0.35 it held to the limit)
    edge_hook_lead_factor: float = 0.35


GRASP = GraspTuning()
DRAWER = DrawerTuning()
DOOR = DoorTuning()
