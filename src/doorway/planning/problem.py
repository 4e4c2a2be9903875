"""Which terms an NLP has: its :class:`Structure` (from the scene) and :func:`problem_for`.

The structure is everything that fixes the shape of the NLP (scenes with equal structures share
one template, one compiled library and one solver); :func:`problem_for` is the one place that
turns it into the list of terms: the footprint's covering discs, the arm model, the paper's or
the robust formulation's reach, door and terminal terms, the costs.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..scene import Scene
from .formulation import Formulation
from .model import CoupledModel
from .terms import clearance, costs, grasp, motion
from .terms.base import Problem


@dataclass(frozen=True)
class Structure:
    """What fixes the shape of the NLP; scenes with equal structures share one solver."""

    formulation: Formulation
    drive: str  # "unicycle" or "omni"
    steps: int  # N
    obstacles: int  # number of disc obstacles
    objective: str = "effort"  # "effort" (duration fixed to T) or "time" (duration <= T, costed)
    bounded: bool = False  # the scene has a [bounds] box (four rows per corner and knot)
    cover: int = 1  # covering discs of the base footprint (1: a disc base)
    arm: bool = False  # the planar arm model (mount -> handle with the link radius) while grasping
    vertices: int = 0  # footprint polygon corners the [bounds] rows hold (0: a disc, or no box)
    push: bool = False  # the contact schedule has a push (set from the guess's: build_nlp)
    switch: bool = False  # the schedule has more than one contact (set from the guess's)
    n_pieces: int = 0  # pieces of the guess's schedule (Guess.pieces; set with free steps)
    closer: bool = False  # the door has a closer: the let-go panel's sweep is kept clear

    @property
    def phased(self) -> bool:
        return self.formulation.reach == "phases"

    @property
    def free_phases(self) -> bool:
        """The pieces' step lengths are free (constant states tau) when the duration is costed,
        and for a contact switch, whose switching times are then decision variables (the
        duration fixed to T: the pieces share it). Otherwise the steps are T/N, the pieces sized
        by the guess."""
        return self.phased and (self.objective == "time" or self.switch)

    @property
    def pieces(self) -> int:
        """How many free piece steps tau there are: the guess's pieces (3 for one contact
        without a release, a push door's; 4 with a pull's release; 7 for a switch), the three
        phases when none are given; 0 when the steps are T/N."""
        return (self.n_pieces or 3) if self.free_phases else 0

    @property
    def push_point(self) -> bool:
        """A push's point along the panel is a decision variable (a constant state s_push)."""
        return self.phased and self.push

    @property
    def sigma_rows(self) -> bool:
        """The door's start, end and range are rows, not bounds (phased; see template())."""
        return self.phased


def structure_of(scene: Scene, form: Formulation) -> Structure:
    return Structure(
        form,
        scene.robot.drive,
        scene.planner.steps,
        len(scene.obstacles),
        scene.planner.objective,
        scene.bounds is not None,
        len(scene.robot.cover),
        scene.robot.arm_radius > 0.0,
        len(scene.robot.shape.vertices) if scene.bounds and form.bounds == "footprint" else 0,
        closer=form.reach == "phases" and scene.door.closer_stiffness > 0.0,
    )


def problem_for(st: Structure) -> Problem:
    """The terms of ``st``'s NLP, in the order of their rows within a stage."""
    form, wts = st.formulation, st.formulation.weights
    problem = Problem(CoupledModel(st.drive).nu)
    add = problem.add
    add(motion.DYNAMICS)  # first: closes the gap to the next stage
    add(motion.START_POSE)
    if st.sigma_rows:
        add(motion.DOOR_CLOSED)
    if st.free_phases:
        add(motion.duration(st.steps, st.pieces, exact=st.objective != "time"))
        add(motion.piece_times(st.pieces))
        if st.objective == "time":
            add(costs.time(wts, st.pieces))
    add(clearance.clearance(form, st.cover, st.obstacles))
    if st.bounded:
        add(clearance.bounds(form, st.vertices))
    if st.closer:
        add(clearance.closer_sweep(st.cover))
    if st.phased:
        add(grasp.REACH)
        add(grasp.CONTACT_SIDE)
    if st.arm:
        add(grasp.ARM_CLEARANCE)
        add(grasp.WRIST_CLEARANCE)
        add(grasp.ARM_SIDE)
    if st.push:
        add(grasp.PUSH_ONLY)
    if st.push_point:
        add(grasp.push_point(wts))
    if st.sigma_rows:
        add(motion.DOOR_RANGE)
    if form.terminal == "quadratic":
        add(costs.terminal_quadratic(wts))
    else:
        add(costs.GOAL_POSITION)
        if st.sigma_rows:
            add(motion.DOOR_OPEN)
        add(costs.terminal_heading(wts))
        add(costs.terminal_position(wts))
    if st.drive == "omni":
        add(motion.SPEED)
    if form.midpoint_clearance:
        add(clearance.midpoint_clearance(form, st.cover, st.obstacles))
        if st.arm:
            add(grasp.ARM_CLEARANCE_MID)
            add(grasp.WRIST_CLEARANCE_MID)
        if st.switch:
            add(grasp.REACH_MID)
    add(costs.effort(wts, st.drive))
    if form.reach == "penalty":
        add(grasp.manipulation(form))
    return problem
