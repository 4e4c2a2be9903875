"""Figure of a plan: a top-down view of the scene next to the time histories of the plan.

The figure is drawn with matplotlib's object API (:class:`~matplotlib.figure.Figure` plus the Agg
canvas), so it never needs a display and never touches pyplot's global state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Colormap, ListedColormap, Normalize, to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle, Wedge

from .kinematics import door_moving, moving_runs, sample
from .plan import Plan
from .planning.formulation import WRIST_OFFSET, WRIST_RADIUS
from .scene import Scene

__all__ = ["plot_plan"]

FIGSIZE = (15.0, 8.0)  # [in]
DPI = 110
N_DOOR_SNAPSHOTS = 6
N_BASE_SNAPSHOTS = 12
REVERSE_SPEED = 0.02  # [m/s] forward speed below minus this is drawn as reversing
N_REACH_SNAPSHOTS = 3
VIEW_MARGIN = 0.35  # [m] around everything shown in the top-down view

# colours (colour-blind safe, print friendly)
C_WALL = "0.15"
C_BASE_PATH = "#d95f02"
C_HANDLE = "#c2185b"
C_REACH = "#1b9e77"
C_OBSTACLE = "0.55"
C_LIMIT = "0.35"
C_MOVING = "#fdd9a0"
C_CONTACT = "#7b3294"  # the contact schedule

Point = tuple[float, float]  # [m] world frame


@dataclass(frozen=True)
class _Fine:
    """The plan resampled between knots: exact motion under the piecewise-constant controls."""

    t: np.ndarray  # [s]
    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    theta_base: np.ndarray  # [rad]
    theta_door: np.ndarray  # [rad]


def plot_plan(
    scene: Scene,
    plan: Plan,
    path: str | Path,
    *,
    title: str | None = None,
    substeps: int = 10,
) -> Path:
    """Draw ``plan`` in ``scene`` and write the figure as a PNG to ``path``.

    Left: top-down view (walls, door panel snapshots coloured by time, handle and base paths, the
    base's footprint (disc or polygon) with its arm mount, the planar arm and the reach annulus
    about the mount while the door moves, start/goal, obstacles, bounds). Right: velocity, base
    turn rate, door rate, door opening angle and arm-mount-to-handle distance against time, with
    their limits.

    ``substeps`` is the number of points per knot interval used to draw the base path (the exact
    arc under constant controls); 1 draws straight lines between knots.
    Returns the path written.
    """
    path = Path(path)
    fig = _figure(scene, plan, title=title, substeps=substeps)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix.lower().lstrip(".")
    fig.savefig(path, dpi=DPI, format=fmt if fmt in ("png", "pdf", "svg") else "png")
    return path


def _figure(scene: Scene, plan: Plan, *, title: str | None, substeps: int) -> Figure:
    """The figure of :func:`plot_plan`, not yet written."""
    fine = _resample(plan, max(1, int(substeps)))
    moving = _moving_intervals(plan)
    cmap = _time_colormap()
    t0, t1 = float(plan.t[0]), float(plan.t[-1])
    norm = Normalize(vmin=t0, vmax=t1 if t1 > t0 else t0 + 1.0)

    fig = Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1, 2, width_ratios=(2.05, 1.0))
    left = grid[0, 0].subgridspec(2, 1, height_ratios=(1.0, 0.11))
    right = grid[0, 1].subgridspec(5, 1)
    ax_map = fig.add_subplot(left[0, 0])
    ax_legend = fig.add_subplot(left[1, 0])
    ax_legend.set_axis_off()
    axes = [fig.add_subplot(right[0, 0])]
    axes += [fig.add_subplot(right[i, 0], sharex=axes[0]) for i in range(1, 5)]

    handles, labels = _draw_map(ax_map, scene, plan, fine, moving, cmap, norm)
    ax_legend.legend(
        handles,
        labels,
        loc="center",
        ncol=5,
        fontsize=8.5,
        frameon=False,
        handlelength=2.4,
        columnspacing=1.6,
    )
    # time colour scale, above the map's top-right corner (never over the scene)
    cax = ax_map.inset_axes((0.72, 1.015, 0.28, 0.018))
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, orientation="horizontal")
    cax.xaxis.set_ticks_position("top")
    cax.tick_params(labelsize=7.5, length=2, pad=1)
    cax.set_ylabel("t [s]  ", fontsize=8.5, rotation=0, ha="right", va="center")
    _draw_time_plots(axes, scene, plan, fine, moving)

    if title is None:
        title = f"{plan.scene}: {plan.door_type} door, {plan.drive}, status {plan.status}"
    fig.suptitle(title, fontsize=14)
    return fig


# ---- data preparation ------------------------------------------------------------------------


def _resample(plan: Plan, substeps: int) -> _Fine:
    """States on ``substeps`` points per interval: the verifier's exact motion between knots.

    (A plan whose knots do not follow its controls shows a jump at the next knot.)
    """
    if plan.n_steps < 1:
        return _Fine(
            plan.t.copy(),
            plan.x.copy(),
            plan.y.copy(),
            plan.theta_base.copy(),
            plan.theta_door.copy(),
        )
    return _Fine(*sample(plan, substeps))


def _moving_intervals(plan: Plan) -> list[tuple[int, int]]:
    """Runs of knot intervals in which the door moves, as (first knot, last knot) pairs."""
    return moving_runs(door_moving(plan))


def _time_colormap() -> Colormap:
    """Light-to-dark sequential colormap for time, without its near-white start."""
    return ListedColormap(colormaps["Blues"](np.linspace(0.3, 1.0, 256)), name="doorway_time")


def _handle_xy(scene: Scene, theta_door: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    hx, hy = scene.door.hinge
    d = scene.door.handle_distance
    return hx + d * np.cos(theta_door), hy + d * np.sin(theta_door)


def _body_point(p: tuple[float, float], pose: tuple[float, float, float]) -> tuple[float, float]:
    """A base-frame point at base pose (x, y, heading), in the world [m]."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1])


def _grip_point(
    scene: Scene, theta_door: float, face: int = 1, push: bool = False
) -> tuple[float, float]:
    """The handle pushed ``handle_offset`` off the panel on the start side (``face`` +1) or the
    goal side (-1), or for a push the face itself: where the arm touches the door (the
    verifier's planar arm model) [m]."""
    hx, hy = scene.door.handle(theta_door)
    d = scene.door
    off = face * scene.start_side * (0.5 * d.thickness if push else d.handle_offset)
    return (hx - off * math.sin(theta_door), hy + off * math.cos(theta_door))


def _wrist_centre(mount: np.ndarray, grip: np.ndarray) -> np.ndarray:
    """Centre of the planar arm's wrist-1 disc (doorway.planning.formulation.WRIST_OFFSET) [m]."""
    d = np.asarray(mount, dtype=float) - np.asarray(grip, dtype=float)
    u = d / max(float(np.linalg.norm(d)), 1e-12)
    return np.asarray(grip) + WRIST_OFFSET[0] * u + WRIST_OFFSET[1] * np.array([-u[1], u[0]])


def _band(a: tuple[float, float], b: tuple[float, float], half_width: float) -> np.ndarray:
    """(4, 2) corners of the rectangle of ``half_width`` [m] about segment a -> b."""
    d = np.subtract(b, a)
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12) * half_width
    return np.array([np.add(a, n), np.add(b, n), np.subtract(b, n), np.subtract(a, n)])


def _front_extent(shape) -> float:
    """How far the footprint reaches ahead of the base origin [m] (a disc: its radius)."""
    return shape.radius if shape.is_disc else float(np.max(shape.array[:, 0]))


def _snapshot_knots(first: int, last: int, count: int) -> list[int]:
    """About ``count`` knot indices evenly spaced over [first, last], without repeats."""
    if last <= first:
        return [first]
    return sorted({round(v) for v in np.linspace(first, last, count)})


# ---- top-down view ---------------------------------------------------------------------------


def _draw_map(
    ax: Axes,
    scene: Scene,
    plan: Plan,
    fine: _Fine,
    moving: list[tuple[int, int]],
    cmap: Colormap,
    norm: Normalize,
) -> tuple[list[Artist], list[str]]:
    """Draw the top-down view, layer after layer; return the legend's handles and labels."""
    view = _draw_surroundings(ax, scene)  # points the view must show
    knots = (moving[0][0], moving[-1][1]) if moving else None  # the door's first/last moving knot
    view += _draw_door(ax, scene, plan, fine, knots, cmap, norm)
    view += _draw_arm(ax, scene, plan, knots)
    view += _draw_base(ax, scene, plan, fine, cmap, norm)
    view += _draw_start_goal(ax, scene)
    _frame_view(ax, view, scene.door.hinge)
    return _map_legend(ax, scene, bool(moving), cmap)


def _draw_surroundings(ax: Axes, scene: Scene) -> list[Point]:
    """Walls, the bounds box and the disc obstacles; the points the view must show."""
    view: list[Point] = []
    for i, (a, b) in enumerate(scene.wall_segments):
        ax.plot(
            [a[0], b[0]],
            [a[1], b[1]],
            color=C_WALL,
            lw=3,
            solid_capstyle="butt",
            zorder=3,
            label="wall" if i == 0 else None,
        )

    if scene.bounds is not None:
        (x0, x1), (y0, y1) = scene.bounds
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                fill=False,
                ls=":",
                lw=1.3,
                ec="0.3",
                zorder=1,
                label="bounds",
            )
        )
        view += [(x0, y0), (x1, y1)]

    for i, o in enumerate(scene.obstacles):
        ax.add_patch(
            Circle(
                o.center,
                o.radius,
                fc=C_OBSTACLE,
                ec="0.3",
                lw=0.8,
                zorder=2,
                label="obstacle" if i == 0 else None,
            )
        )
        view += [
            (o.center[0] - o.radius, o.center[1] - o.radius),
            (o.center[0] + o.radius, o.center[1] + o.radius),
        ]
    return view


def _draw_door(
    ax: Axes,
    scene: Scene,
    plan: Plan,
    fine: _Fine,
    knots: tuple[int, int] | None,
    cmap: Colormap,
    norm: Normalize,
) -> list[Point]:
    """Panel snapshots over the time the door moves (``knots``: its first and last moving
    knot), the closed and the final panel, the hinge and the handle's path."""
    door = scene.door
    hinge = door.hinge
    moving = knots is not None
    view: list[Point] = []
    k_first, k_last = knots if knots else (0, 0)
    door_knots = _snapshot_knots(k_first, k_last, N_DOOR_SNAPSHOTS) if moving else []
    for k in door_knots:
        edge = door.free_edge(float(plan.theta_door[k]))
        ax.plot(
            [hinge[0], edge[0]],
            [hinge[1], edge[1]],
            color=cmap(norm(plan.t[k])),
            lw=2.2,
            solid_capstyle="round",
            zorder=4,
        )
        view.append(edge)
    closed_edge = door.free_edge(door.closed_angle)
    final_edge = door.free_edge(float(plan.theta_door[-1]))
    ax.plot(
        [hinge[0], closed_edge[0]],
        [hinge[1], closed_edge[1]],
        color="0.1",
        lw=4.2,
        ls=(0, (1.2, 0.8)),
        solid_capstyle="butt",
        zorder=5,
        label="door closed" if moving else "door (never moves)",
    )
    if moving:
        ax.plot(
            [hinge[0], final_edge[0]],
            [hinge[1], final_edge[1]],
            color=cmap(1.0),
            lw=4.2,
            solid_capstyle="round",
            zorder=5,
            label=f"door, final (t = {plan.t[-1]:.3g} s)",
        )
    view += [closed_edge, final_edge]
    ax.plot(
        [hinge[0]],
        [hinge[1]],
        "o",
        ms=8,
        mfc="0.1",
        mec="white",
        mew=1.2,
        zorder=7,
        label="hinge",
    )

    hx, hy = _handle_xy(scene, fine.theta_door)
    ax.plot(hx, hy, ls="--", lw=1.6, color=C_HANDLE, zorder=6, label="handle path")
    view += list(zip(hx.tolist(), hy.tolist(), strict=True))
    return view


def _draw_arm(ax: Axes, scene: Scene, plan: Plan, knots: tuple[int, int] | None) -> list[Point]:
    """The reach annulus about the arm mount, and the planar arm (mount -> grip point, link
    width) with its wrist-1 disc, at a few instants while the door moves."""
    robot = scene.robot
    view: list[Point] = []
    if knots is None:
        return view
    reach_knots = _snapshot_knots(*knots, N_REACH_SNAPSHOTS)
    r_min, r_max = robot.reach
    drawn = 0
    for k in reach_knots:
        held = [c for c in plan.contacts if c.covers(np.array(plan.t[k]))]
        if plan.contacts and not held:
            continue  # between two contacts (a switch) the arm holds nothing
        i, drawn = drawn, drawn + 1
        pose = (float(plan.x[k]), float(plan.y[k]), float(plan.theta_base[k]))
        m = _body_point(robot.arm_mount, pose)
        ax.add_patch(
            Wedge(
                m,
                r_max,
                0.0,
                360.0,
                width=r_max - r_min,
                fc=(*to_rgb(C_REACH), 0.07),
                ec=(*to_rgb(C_REACH), 0.6),
                ls="--",
                lw=0.8,
                zorder=1.5,
                label=f"reach [{r_min:g}, {r_max:g}] m" if i == 0 else None,
            )
        )
        c = held[0] if held else None
        g = _grip_point(
            scene,
            float(plan.theta_door[k]),
            1 if c is None else c.face_sign,
            c is not None and c.mode == "push",
        )
        if robot.arm_radius > 0.0:
            ax.add_patch(
                Polygon(
                    _band(m, g, robot.arm_radius),
                    closed=True,
                    fc=(*to_rgb(C_REACH), 0.35),
                    ec=C_REACH,
                    lw=0.8,
                    zorder=6,
                    gid="arm",
                    label=f"arm, {2 * robot.arm_radius:g} m wide" if i == 0 else None,
                )
            )
            ax.add_patch(
                Circle(
                    _wrist_centre(m, g),
                    WRIST_RADIUS,
                    fc=(*to_rgb(C_REACH), 0.35),
                    ec=C_REACH,
                    lw=0.8,
                    zorder=6,
                    gid="wrist",
                    label="wrist 1" if i == 0 else None,
                )
            )
        ax.plot(
            [m[0], g[0]],
            [m[1], g[1]],
            color=C_REACH,
            lw=1.4,
            zorder=6.1,
            marker="o",
            ms=3.5,
            markevery=[1],
            label="arm (mount to grip)" if i == 0 and robot.arm_radius <= 0.0 else None,
        )
        view += [(m[0] - r_max, m[1] - r_max), (m[0] + r_max, m[1] + r_max)]
    return view


def _draw_base(
    ax: Axes, scene: Scene, plan: Plan, fine: _Fine, cmap: Colormap, norm: Normalize
) -> list[Point]:
    """The base's path (dashed where it reverses) and its footprint, heading and arm mount at
    instants evenly spaced in time."""
    robot = scene.robot
    n = plan.n_steps
    view: list[Point] = []
    ax.plot(fine.x, fine.y, color=C_BASE_PATH, lw=1.8, zorder=5, label="base path")
    per = (len(fine.t) - 1) // max(n, 1)  # fine points per interval
    forward = plan.body_velocity[0] if n >= 1 and per >= 1 else np.zeros(0)
    first = True
    for k in np.flatnonzero(forward < -REVERSE_SPEED):  # driving backwards: dashed overlay
        seg = slice(k * per, (k + 1) * per + 1)
        ax.plot(
            fine.x[seg],
            fine.y[seg],
            color="0.1",
            lw=1.8,
            ls=(0, (1.5, 1.5)),
            zorder=5.5,
            label="base path, reversing" if first else None,
        )
        first = False
    shape = robot.shape
    show_mount = robot.arm_mount != (0.0, 0.0) or robot.arm_radius > 0.0
    r = shape.circumradius  # [m] (the disc's radius)
    # footprints evenly spaced in time (knots need not be), with the arm mount
    times = np.linspace(float(fine.t[0]), float(fine.t[-1]), N_BASE_SNAPSHOTS)
    for j in np.unique(np.clip(np.searchsorted(fine.t, times), 0, len(fine.t) - 1)):
        pose = (float(fine.x[j]), float(fine.y[j]), float(fine.theta_base[j]))
        c = pose[:2]
        color = cmap(norm(fine.t[j]))
        for fill in (True, False):
            style = {"fc": color, "alpha": 0.10, "ec": "none", "zorder": 2}
            if not fill:
                style = {"fill": False, "ec": color, "lw": 0.9, "zorder": 2.2}
            if shape.is_disc:
                patch = Circle(c, shape.radius, **style)
            else:
                patch = Polygon(shape.world_vertices(*pose), closed=True, **style)
            patch.set_gid("footprint" if fill else "footprint-outline")
            ax.add_patch(patch)
        th = pose[2]
        nose = _front_extent(shape)
        ax.plot(
            [c[0], c[0] + 0.8 * nose * math.cos(th)],
            [c[1], c[1] + 0.8 * nose * math.sin(th)],
            color=color,
            lw=1.6,
            solid_capstyle="round",
            zorder=2.2,
        )
        if show_mount:
            m = _body_point(robot.arm_mount, pose)
            ax.plot([m[0]], [m[1]], marker="+", ms=7, mew=1.4, color=color, ls="none", zorder=2.3)
    view += [(float(np.min(fine.x)) - r, float(np.min(fine.y)) - r)]
    view += [(float(np.max(fine.x)) + r, float(np.max(fine.y)) + r)]
    return view


def _draw_start_goal(ax: Axes, scene: Scene) -> list[Point]:
    """Start and goal: a dot, the heading's arrow and the name."""
    shape = scene.robot.shape
    r = shape.circumradius  # [m] (the disc's radius)
    view: list[Point] = []
    for pose, name, face in ((scene.start, "start", "white"), (scene.goal, "goal", "0.1")):
        ax.plot(
            [pose.x], [pose.y], marker="o", ms=8, mfc=face, mec="0.1", mew=1.3, ls="none", zorder=8
        )
        arrow = 1.3 * _front_extent(shape)  # [m]
        tip = (pose.x + arrow * math.cos(pose.heading), pose.y + arrow * math.sin(pose.heading))
        ax.annotate(
            "",
            xy=tip,
            xytext=(pose.x, pose.y),
            zorder=8,
            arrowprops={
                "arrowstyle": "-|>",
                "color": "0.1",
                "lw": 1.6,
                "mutation_scale": 14,
                "shrinkA": 0,
                "shrinkB": 0,
            },
        )
        ax.annotate(
            name,
            (pose.x, pose.y - r - 0.04),
            ha="center",
            va="top",
            fontsize=10,
            fontweight="bold",
            zorder=9,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )
        view += [(pose.x - r, pose.y - r), (pose.x + r, pose.y + r)]
    return view


def _frame_view(ax: Axes, view: list[Point], hinge: Point) -> None:
    """View limits on the region of interest (not the full wall extent), axes and grid."""
    pts = np.array([p for p in view if np.all(np.isfinite(p))], dtype=float)
    if len(pts) == 0:
        pts = np.array([hinge], dtype=float)
    lo, hi = pts.min(axis=0) - VIEW_MARGIN, pts.max(axis=0) + VIEW_MARGIN
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.4, color="0.88", zorder=0)
    ax.set_axisbelow(True)
    ax.set_title("top-down view", fontsize=11, loc="left", y=1.008)


def _map_legend(
    ax: Axes, scene: Scene, moving: bool, cmap: Colormap
) -> tuple[list[Artist], list[str]]:
    """The top-down view's legend: its artists' labels and the proxies of unlabelled ones."""
    robot = scene.robot
    shape = robot.shape
    show_mount = robot.arm_mount != (0.0, 0.0) or robot.arm_radius > 0.0
    handles, labels = ax.get_legend_handles_labels()
    extra = [
        (
            Line2D([], [], color=cmap(0.55), lw=2.2),
            "door, while moving",
        ),
        (
            Line2D(
                [],
                [],
                marker="o" if shape.is_disc else "s",
                ms=13,
                mfc=(*cmap(0.55)[:3], 0.12),
                mec=cmap(0.55),
                ls="none",
            ),
            "base footprint + heading",
        ),
        (
            Line2D([], [], marker=r"$\rightarrow$", ms=14, color="0.1", ls="none"),
            "start / goal heading",
        ),
    ]
    if show_mount:
        extra.append(
            (Line2D([], [], marker="+", ms=7, mew=1.4, color=cmap(0.55), ls="none"), "arm mount")
        )
    if moving:  # the door-snapshot entry goes next to the other door entries
        order = labels.index("hinge") if "hinge" in labels else len(labels)
        handles[order:order] = [extra[0][0]]
        labels[order:order] = [extra[0][1]]
    handles += [h for h, _ in extra[1:]]
    labels += [lab for _, lab in extra[1:]]
    return handles, labels


# ---- time plots ------------------------------------------------------------------------------


def _steps(ax: Axes, t: np.ndarray, u: np.ndarray, **kw: object) -> None:
    """Piecewise-constant control ``u`` (N values) on knots ``t`` (N+1) as a step line."""
    ax.plot(t, np.append(u, u[-1]) if len(u) else u, drawstyle="steps-post", **kw)


def _limits(ax: Axes, bound: float, values: np.ndarray, label: str | None = None) -> None:
    """Dashed lines at +-bound; y range symmetric with headroom for a legend."""
    for i, b in enumerate((bound, -bound)):
        ax.axhline(b, color=C_LIMIT, ls="--", lw=0.9, label=label if i == 0 else None)
    finite = np.abs(values[np.isfinite(values)])
    top = max(1.5 * bound, 1.1 * float(finite.max()) if finite.size else 0.0)
    ax.set_ylim(-top, top)


def _draw_contacts(ax: Axes, plan: Plan) -> None:
    """The plan's contact schedule on the opening axes: lines at t_start and t_end, and beside
    them the mode, the face and the contact point's distance from the hinge (after t_end,
    where the door stands still; before t_start for a contact late in the plan), one above
    the other when there are several (a contact switch)."""
    t_end = float(plan.t[-1])
    n = len(plan.contacts)
    for i, c in enumerate(plan.contacts):
        ax.axvline(c.t_start, color=C_CONTACT, lw=1.0, ls="-.", zorder=1)
        ax.axvline(c.t_end, color=C_CONTACT, lw=1.0, ls="-.", zorder=1)
        late = c.t_end > 0.6 * t_end
        ax.annotate(
            f"{c.mode}: {c.face.replace('_', '-')} face,\n{c.distance:.2f} m from the hinge",
            xy=(c.t_start if late else c.t_end, 0.5 if n == 1 else 0.75 - 0.5 * i / (n - 1)),
            xytext=(-4 if late else 4, 0),
            textcoords="offset points",
            xycoords=("data", "axes fraction"),
            ha="right" if late else "left",
            va="center",
            fontsize=7.5,
            color=C_CONTACT,
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": C_CONTACT, "lw": 0.6},
        )


def _draw_time_plots(
    axes: list[Axes],
    scene: Scene,
    plan: Plan,
    fine: _Fine,
    moving: list[tuple[int, int]],
) -> None:
    robot, door = scene.robot, scene.door
    t = plan.t
    n = plan.n_steps
    ax_v, ax_w, ax_wd, ax_th, ax_d = axes

    for i, ax in enumerate(axes):
        for j, (k0, k1) in enumerate(moving):
            ax.axvspan(
                t[k0],
                t[k1],
                color=C_MOVING,
                alpha=0.55,
                lw=0,
                zorder=0,
                label="door moving" if (i == 4 and j == 0) else None,
            )

    # (1) translational velocity
    if plan.drive == "omni" and "vx" in plan.controls:
        vx, vy = plan.controls["vx"], plan.controls["vy"]
        speed = np.hypot(vx, vy)
        _steps(ax_v, t, vx, color="#1f77b4", lw=1.5, label="$v_x$")
        _steps(ax_v, t, vy, color="#d95f02", lw=1.5, label="$v_y$")
        _steps(ax_v, t, speed, color="0.45", lw=0.9, ls=":", label="$|v|$")
        ax_v.set_ylabel("$v_x, v_y$ [m/s]")
    else:
        speed = plan.controls.get("v", np.zeros(n))
        _steps(ax_v, t, speed, color="#1f77b4", lw=1.5, label="$v$")
        ax_v.set_ylabel("$v$ [m/s]")
    _limits(ax_v, robot.max_speed, speed, "limit")

    # (2) base turn rate
    omega = plan.controls.get("omega_base", np.zeros(n))
    _steps(ax_w, t, omega, color="#1f77b4", lw=1.5)
    _limits(ax_w, robot.max_turn_rate, omega)
    ax_w.set_ylabel(r"$\omega_\mathrm{base}$ [rad/s]")

    # (3) door rate
    omega_door = plan.controls.get("omega_door", np.zeros(n))
    _steps(ax_wd, t, omega_door, color="#1f77b4", lw=1.5)
    _limits(ax_wd, robot.max_door_rate, omega_door)
    ax_wd.set_ylabel(r"$\omega_\mathrm{door}$ [rad/s]")

    # (4) door opening
    ax_th.plot(fine.t, np.degrees(fine.theta_door - door.closed_angle), color="#1f77b4", lw=1.5)
    ax_th.axhline(0.0, color=C_LIMIT, ls=":", lw=0.9)
    ax_th.axhline(math.degrees(door.swing), color=C_LIMIT, ls="--", lw=0.9)
    ax_th.set_ylabel("opening [deg]")
    ax_th.text(
        0.01,
        math.degrees(door.swing),
        f" full swing {math.degrees(door.swing):+.0f}°",
        transform=ax_th.get_yaxis_transform(),
        ha="left",
        va="top" if door.swing > 0 else "bottom",
        fontsize=8,
        color=C_LIMIT,
    )

    _draw_contacts(ax_th, plan)

    # (5) arm-mount-to-handle distance (what the reach bounds)
    hx, hy = _handle_xy(scene, fine.theta_door)
    mx, my = robot.arm_mount
    c, s = np.cos(fine.theta_base), np.sin(fine.theta_base)
    px, py = fine.x + c * mx - s * my, fine.y + s * mx + c * my
    ax_d.plot(fine.t, np.hypot(px - hx, py - hy), color="#1f77b4", lw=1.5)
    ax_d.axhline(robot.r_min, color=C_LIMIT, ls="--", lw=0.9)
    ax_d.axhline(robot.r_max, color=C_LIMIT, ls="--", lw=0.9, label="$r_\\min$, $r_\\max$")
    ax_d.set_ylabel("base–handle [m]" if robot.arm_mount == (0.0, 0.0) else "mount–handle [m]")
    ax_d.set_xlabel("t [s]")

    for ax in axes:
        ax.grid(True, lw=0.4, color="0.88")
        ax.set_axisbelow(True)
        ax.tick_params(labelsize=8.5)
        ax.yaxis.label.set_size(9.5)
        ax.margins(x=0, y=0.08)
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    legend_style = {"fontsize": 7.5, "frameon": True, "framealpha": 0.85, "borderpad": 0.3}
    ax_v.legend(loc="upper right", ncol=4, **legend_style)
    ax_d.legend(loc="best", ncol=2, **legend_style)
    ax_v.set_title("controls and states", fontsize=11)
    ax_v.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
