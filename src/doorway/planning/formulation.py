"""Formulations: which variant of each part of the paper's NLP is used.

Each field is one departure from the paper, so each can be switched alone and measured
(see docs/formulation.md). ``PAPER`` is the faithful baseline; ``ROBUST`` is the default.
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Weights:
    """Cost weights. The paper gives none; these are ours."""

    effort: tuple[float, ...] = (1.0, 0.5, 1.0)  # R diagonal for (v, omega_base, omega_door)
    effort_omni_lateral: float = 1.0  # R entry for vy (omni only)
    manipulation: float = 1000.0  # w_m [cost] / ([m^2] [rad/s])
    terminal: tuple[float, float, float, float] = (1000.0, 1000.0, 100.0, 1000.0)  # Q_f diagonal
    terminal_heading: float = 20.0  # [cost] per (1 - cos heading error) (robust)
    terminal_position: float = 100.0  # [cost] / [m^2] inside the goal box (robust)
    time: float = 10.0  # [cost] / [s] of plan duration ([planner] objective = "time")
    push_point: float = 1000.0  # [cost] / [m^2] a push's point away from the handle's distance
    # (free, the point went to the ends of its range and 10 of 54 forced pushes failed in
    # physics, against 3-4 at the handle; benchmarks/simulation.md)


@dataclass(frozen=True)
class Formulation:
    name: str
    dynamics: str  # "euler" (paper eq. 13) or "exact" (arc under held input)
    clearance: str  # "paper" (three-case closest point, eqs. 7-8) or "clamped" (C1 clamp)
    door_segment: str  # "handle" (paper: hinge -> handle) or "panel" (hinge -> free edge)
    reach: str  # "penalty" (paper eq. 6, soft) or "phases" (hard reach while the door moves)
    guess: str  # "straight" (paper-style line) or "three-phase" (collision-free)
    midpoint_clearance: bool  # also keep clearance at each interval's midpoint
    terminal: str  # "quadratic" (paper Q_f) or "constrained" (hard goal + door, heading in cost)
    penalty_smoothing: float = 0.0  # eps of the smoothed max/abs in C_manip (0: paper's exact)
    weights: Weights = Weights()
    bounds: str = "centre"  # [bounds]: "centre" (paper's state box, eqs. 14-15) or "footprint"
    # (the whole base, its polygon's corners or its disc, inside the box)


PAPER = Formulation(
    name="paper",
    dynamics="euler",
    clearance="paper",
    door_segment="handle",
    reach="penalty",
    guess="straight",
    midpoint_clearance=False,
    terminal="quadratic",
)

ROBUST = Formulation(
    name="robust",
    dynamics="exact",
    clearance="clamped",
    door_segment="panel",
    reach="phases",
    guess="three-phase",
    midpoint_clearance=True,
    terminal="constrained",
    bounds="footprint",
)

FORMULATIONS = {f.name: f for f in (PAPER, ROBUST)}

# Intermediate variants, one departure at a time, measured in benchmarks/formulations.py.
_SMOOTH = replace(PAPER, name="paper+smooth", clearance="clamped", penalty_smoothing=1e-3)
_SMOOTH_GUESS = replace(_SMOOTH, name="paper+smooth+guess", guess="three-phase")
ABLATIONS = {
    f.name: f
    for f in (
        PAPER,
        _SMOOTH,
        replace(PAPER, name="paper+guess", guess="three-phase"),
        _SMOOTH_GUESS,
        replace(
            _SMOOTH_GUESS, name="paper+smooth+guess+exact", dynamics="exact", door_segment="panel"
        ),
        ROBUST,
    )
}

GOAL_BOX = 0.02  # [m] half-width of the terminal position box (robust)
REACH_MARGIN = 0.01  # [m] the hard reach annulus is this much inside [r_min, r_max] (robust),
# because it binds at the knots only and the distance may dip between them
RELEASE_TIME = 2.5  # [s] after a pull door's last motion the base stands still this long
# (robust; the guess sizes it): the gripper lets go and backs off (the simulator's backoff_time,
# 1 s) and the arm is stowed (~1.5 s) before the base drives on; driving at once swept the arm
# into the panel
REACH_TIME = 3.0  # [s] the door does not move before this (robust; the guess sizes the approach
# phase, and with free phases a row keeps it): the arm needs it to reach the handle from its
# stowed posture (the simulator's pregrasp_time); plans that moved the door at 1.5 s paused
# the plan clock or never closed the grasp
# The UR10's wrist-1 link while it holds a handle (shoulder, elbow and wrist-1 axes horizontal,
# the hand along the face normal), measured in doorway's simulator on a held push and a held
# pull: its capsule (0.05 m thick) lies 0.18-0.31 m from the grip point back along the line to
# the mount, and reaches 0.175 m (median over the hold), at most 0.19 m, to that line's left
# (the UR's shoulder offset d4 = 0.164 m, UR10 DH); the forearm's end beside it, 0.17-0.19 m.
# The disc below holds both to 0.19 m; the planner keeps terms.grasp.WRIST_MARGIN more.
WRIST_OFFSET = (0.25, 0.12)  # [m] grip point -> the disc's centre: back along grip -> mount, left
WRIST_RADIUS = 0.07  # [m]
PHASE_DT_RANGE = (0.25, 1.6)  # [-] each free piece's step may shrink/stretch to this times T/N
PHASE_DT_RANGE_TIME = (0.02, 1.6)  # [-] the same with objective = "time" (duration <= T)
PUSH_NEAREST = 0.65  # [-] a push's free point is at least this fraction of the panel's width
# from the hinge (nearer, the same door torque needs more force and the panel's turn moves the
# point less per radian, leaving the fingertips more to slip)
PUSH_EDGE_MARGIN = 0.05  # [m] and at least this far from the free edge (the fingertip pad,
# ~3 cm across, stays on the face while the panel turns under it)
