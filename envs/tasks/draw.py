"""Drawing task of the paper's section V-B2 (figs. 13-15): draw a sinusoid on paper with a pen.

Geometry (m, base frame; the table top is at :data:`~envs.tasks.base.TABLE_TOP_Z` = -0.22):

* **Paper**: an A4 sheet (0.210 m along x by 0.297 m along y, 1 mm thick, visual only: the
  pen's stop collides with the table under it) centred at (0.65, 0.20) on the table; its surface is at
  :data:`PAPER_Z` = -0.219.
* **Target curve** (printed on the paper in light grey): one period of the sinusoid
  ``x = 0.65 + 0.03 sin(2 pi (y - 0.10) / 0.20)`` for y from 0.10 to 0.30 (amplitude
  :data:`TARGET_AMPLITUDE` 30 mm, wavelength :data:`TARGET_WAVELENGTH` 0.20 m, arc length
  :data:`TARGET_LENGTH` = 0.239 m), drawn in the +y direction.
* **Moved target** (reset options ``target_start`` (x, y) m and ``target_heading_deg``, deg):
  the same curve moved rigidly on the paper (:class:`TargetPlacement`): it starts at
  ``target_start`` (default (0.65, 0.10)) and runs towards ``target_heading_deg``
  (counter-clockwise from base +x seen from above; default 90, +y), i.e. the default curve
  turned by heading - 90 deg about its start, which is then shifted there
  (:class:`PlanarMove`: p' = R(heading - 90 deg) (p - (0.65, 0.10)) + target_start). A start
  and a heading are the two things a person changes when drawing elsewhere on a sheet, and the
  retarget of a task-space model takes the same two (``baxter-lfd retarget --move-to X,Y
  --heading-deg DEG``). The whole curve must lie on the paper
  (:func:`validate_target_placement`, an :class:`~envs.base.OptionError` naming both options
  and the starts that fit at that heading). The printed grey target is on a mocap body that
  the reset moves with it; the coverage reward and every metric use the episode's curve.
* **Pen**: a capsule of radius 5 mm and 10 g held rigidly in the gripper: the body ``pen``
  (``gravcomp = 0``, a held object) sits at the tool point and the pen points down the tool z
  axis, so with the gripper pointing down (:data:`~envs.robot.GRIPPER_DOWN`) it is vertical.
  Its tip, the site ``"pen_tip"``, is :data:`PEN_LENGTH` = 0.10 m below the tool point, so the
  tip is on the paper when the tool point is at :data:`DRAW_TOOL_Z` = -0.119. The default
  payload is 0 kg (the pen's own mass is the only held load).

Contact model (a spring-loaded tip; :data:`PEN_TRAVEL` is an assumption): the pen's barrel does
not collide (``contype = conaffinity = 0``); it *touches* the paper when its tip (the site
``pen_tip``, where the tip would be unretracted) is over the sheet, at most
:data:`INK_TOLERANCE` (2 mm) above the paper surface and at most :data:`PEN_TRAVEL` (5 mm) below
it: the tip retracts into the pen without resisting (the depth is reported as
``info["max_depth"]``). At the end of the travel the pen's body meets the sheet: a sphere of
the pen's radius, ``pen_stop``, collides with the table under the sheet (a hard contact, with
nothing else), so the pen cannot be driven through the paper; the arm stalls on it as a real one
would, and the ``press`` reward term penalises pressing there. A few mm of tracking error
therefore neither lifts the pen nor loads the arm: the gripper stays about 0.10 m above the
table. References press the tip :data:`PRESS_DEPTH` (1 mm) below the surface, as a person
presses a pen.

Ink: while touching, the tip's (x, y) is appended to the trace whenever it is at least
:data:`INK_SPACING` (0.5 mm) from the last ink point or starts a new stroke (pen down), so
the ink is sampled by arc length, not by time (a resting pen adds no points).

Metrics (pure functions, used alike for the ink and for a demonstration's tool path; each takes
an optional ``target`` :class:`TargetPlacement`, None the default curve, whose polyline,
samples and KD-trees are built once at import, those of other placements cached per placement
by :func:`target_geometry`):

* :func:`curve_error`: mean distance (m) from the points to the target curve (exact
  point-to-polyline distance on a 0.03 mm polyline), the ``ink_error``;
* :func:`target_error`: mean distance (m) from the target curve (1000 samples uniform in arc
  length) to the nearest point, which penalises missing parts;
* :func:`coverage`: fraction of those target samples within :data:`COVERAGE_TOLERANCE`
  (3 mm) of a point;
* :func:`path_error`: ``curve_error(trace_points(xy))``, the ink error a path would leave if
  it were inked (the demonstrations' measure);
* :func:`mean_squared_jerk`: mean of |third difference|^2 / dt^6 (m^2/s^6) of a path
  resampled at 100 Hz.

Task observation (``obs["task"]``, float64, shape (4,)):

===== ========= ====== ==================================================
index name      unit   meaning
===== ========= ====== ==================================================
0-2   tip       m      pen tip position (base frame)
3     touching  -      1.0 while the tip touches the paper, else 0.0
===== ========= ====== ==================================================

Reward (terms sum to the reward, returned per step in ``info``, accumulated over the physics
steps of a control step; dm_control's ``tolerance`` for the shaped terms):

* ``coverage = coverage_weight * (target samples newly covered this step) / 1000``: the
  episode's sum is ``coverage_weight`` times the final coverage;
* ``stray = -stray_weight * (new ink points farther than 3 mm from the target) *
  INK_SPACING``: minus ``stray_weight`` per metre of ink off the curve;
* ``contact = contact_weight * sum(dt * on_paper * near_target)`` (per second of drawing):
  ``on_paper`` is 1 while the tip's height is in the inking window and falls to 0.1 20 mm
  outside it, ``near_target`` is 1 within 3 mm of the target curve and 0.1 at 23 mm;
* ``press = -press_weight * sum(dt * (1 - within_travel))``: 0 down to half the tip's travel
  (2.5 mm), -0.9 press_weight per second at its end, where the pen's stop meets the sheet.

``info["is_success"]``: at least ``success_coverage`` (0.9) of the target covered with at
most 10 % of the ink points off it.

End-of-episode ``info`` (also at reset, empty; every value a scalar or a fixed shape, so
Gymnasium's vector environments can stack it): ``ink_points`` (n), ``ink_error`` (m, NaN
without ink), ``target_error`` (m, NaN without ink), ``ink_coverage`` ([0, 1]),
``ink_length`` (m, sum of the distances between successive ink points of a stroke),
``ink_strokes`` (pen-downs), ``max_depth`` (m, deepest tip position below the paper
surface while over the paper, 0 if never below), and the episode's target ``target_start``
((2,) m) and ``target_heading_deg`` (deg). Every measure is against the episode's curve. The
trace itself, (n, 2) m, is ``env.unwrapped.task.ink`` and in :meth:`DrawTask.outcome`.

The default reference draws the ideal curve: 0.2 s at rest at the start, 6 s along the curve
with a minimum-jerk progress in y, 0.3 s at rest at the end, with the gripper pointing down;
IK every 10 ms and a cubic spline (:func:`task_to_joint_reference`). It draws the default curve
even when a reset moves the target (the environment's default reference is solved once, at
construction): pass a ``reference`` that draws the moved curve (:func:`ideal_reference` with
``target``, or a retargeted model's).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from scipy.interpolate import interp1d
from scipy.spatial import cKDTree

from dmp_pipeline import Trajectory
from dmp_pipeline.control import EpisodeLog
from dmp_pipeline.dmp import minimum_jerk
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_choice, check_duration, check_number, check_vector

from ..base import OptionError
from ..robot import GRIPPER_DOWN, TOOL_OFFSET, BaxterPhysics
from .base import TABLE_TOP_Z, ReferenceCache, Task, TaskCheck, add_table
from .rewards import Tolerance, check_weight
from .track import joint_reference_from_path

# ----------------------------------------------------------------------------- geometry (m)
#: Paper extent along base x and y (A4, long side along y).
PAPER_SIZE = (0.210, 0.297)
#: Paper centre (x, y), base frame.
PAPER_CENTRE = (0.65, 0.20)
PAPER_THICKNESS = 0.001
#: Height of the paper surface (base frame).
PAPER_Z = TABLE_TOP_Z + PAPER_THICKNESS

#: Pen: length from the tool point to the tip, radius, mass (kg).
PEN_LENGTH = 0.10
PEN_RADIUS = 0.005
PEN_MASS = 0.01
#: Pen length above the tool point (inside the gripper), visual.
PEN_GRIP = 0.03
#: Tool-point height at which the pen tip is on the paper surface (gripper pointing down).
DRAW_TOOL_Z = PAPER_Z + PEN_LENGTH

#: Target sinusoid x = TARGET_X + TARGET_AMPLITUDE sin(2 pi (y - TARGET_Y_START) / TARGET_WAVELENGTH).
TARGET_X = 0.65
TARGET_AMPLITUDE = 0.03
TARGET_WAVELENGTH = 0.20
TARGET_Y_START = 0.10
TARGET_Y_END = 0.30

#: The tip touches when it is at most this high above the paper surface.
INK_TOLERANCE = 0.002
#: Minimum distance between successive ink points of a stroke.
INK_SPACING = 0.0005
#: A target sample is covered when an ink point is this close.
COVERAGE_TOLERANCE = 0.003
#: How far below the paper surface references put the tip (a pressed pen).
PRESS_DEPTH = 0.001
#: Travel of the pen's spring-loaded tip (m; assumption): the tip retracts freely (no force) down
#: to this depth below the paper surface, where the pen's body meets the sheet (a hard contact);
#: ink is laid down to this depth only.
PEN_TRAVEL = 0.005

# ----------------------------------------------------------------------------- timing (s)
DRAW_DURATION = 6.0
HOLD_START = 0.2
HOLD_END = 0.3
IK_STRIDE = 10
#: Rest (s) prepended to a path before IK and cut off again, so the reference starts at rest.
LEAD_IN = 0.5

_POLYLINE_SAMPLES = 8001     # target polyline for curve_error (0.03 mm segments)
N_TARGET_SAMPLES = 1000      # arc-length samples for coverage and target_error
_RGBA_PAPER = (0.97, 0.97, 0.95, 1.0)
_RGBA_TARGET = (0.75, 0.75, 0.75, 1.0)
_RGBA_PEN = (0.1, 0.15, 0.5, 1.0)
_RGBA_INK = np.array([0.05, 0.2, 0.9, 1.0], dtype=np.float32)


# ----------------------------------------------------------------------------- target curve
def target_x(y: np.ndarray, amplitude: float = TARGET_AMPLITUDE) -> np.ndarray:
    """x (m) of the default target sinusoid at ``y`` (m), any shape; ``amplitude`` in m."""
    y = np.asarray(y, dtype=float)
    return TARGET_X + amplitude * np.sin(2.0 * np.pi * (y - TARGET_Y_START) / TARGET_WAVELENGTH)


#: Ink length, as a share of the target sinusoid's length, needed for ``ink_error_below_demos``
#: to count (the check compares distances to the curve; a short stroke near it is no drawing).
#: The reproductions draw 0.245 m of ink along the 0.239 m curve; 0.9 leaves room for a stroke
#: that starts or ends a little inside the curve's ends.
MIN_INK_LENGTH = 0.9

#: Start (x, y) m of the default target curve (the sinusoid's point at y = TARGET_Y_START).
DEFAULT_TARGET_START = (TARGET_X, TARGET_Y_START)
#: Heading of the default target (deg, counter-clockwise from base +x seen from above): the
#: sinusoid is drawn in the +y direction.
DEFAULT_TARGET_HEADING_DEG = 90.0
#: Largest |heading| accepted (deg); any direction is within one turn.
MAX_HEADING_DEG = 360.0


@dataclass(frozen=True)
class PlanarMove:
    """A rigid motion of the horizontal (x, y) plane, z untouched: a turn by ``angle`` (rad,
    counter-clockwise seen from above, i.e. about the base z axis) about the point ``pivot``
    (x, y) m, then a shift that takes ``pivot`` to ``to`` (x, y) m::

        p' = R(angle) (p - pivot) + to          positions (x, y)
        v' = R(angle) v                         velocities, accelerations (x, y)
        p  = R(-angle) (p' - to) + pivot        the inverse (:meth:`inverse`)
        R(a) = [[cos a, -sin a], [sin a, cos a]]

    The identity (angle 0, ``to == pivot``) returns its input unchanged (a copy), bit for bit.
    """

    angle: float = 0.0
    pivot: tuple[float, float] = (0.0, 0.0)
    to: tuple[float, float] = (0.0, 0.0)

    @property
    def is_identity(self) -> bool:
        """Whether the move changes nothing (no turn, no shift)."""
        return self.angle == 0.0 and tuple(self.pivot) == tuple(self.to)

    def rotation(self) -> np.ndarray:
        """R(angle), shape (2, 2)."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        return np.array([[c, -s], [s, c]])

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Moved copy of positions (n, d) or (d,) with d >= 2 (m): x, y moved, any further
        columns (z) unchanged."""
        out = np.array(points, dtype=float)
        if self.is_identity:
            return out
        xy = out[..., :2] - np.asarray(self.pivot, dtype=float)
        out[..., :2] = xy @ self.rotation().T + np.asarray(self.to, dtype=float)
        return out

    def rotate(self, vectors: np.ndarray) -> np.ndarray:
        """Turned copy of vectors (n, d) or (d,) with d >= 2 (velocities, accelerations): x, y
        turned by ``angle``, no shift."""
        out = np.array(vectors, dtype=float)
        if self.angle != 0.0:
            out[..., :2] = out[..., :2] @ self.rotation().T
        return out

    def inverse(self) -> PlanarMove:
        """The move that undoes this one."""
        return PlanarMove(-self.angle, tuple(self.to), tuple(self.pivot))


@dataclass(frozen=True)
class TargetPlacement:
    """Where the target sinusoid lies on the paper: its ``start`` (x, y) m and its ``heading``
    (deg, counter-clockwise from base +x seen from above; the direction from the curve's
    start to its end). The default, start (0.65, 0.10) m and heading 90 deg (+y), is the
    paper's curve; any other is that curve moved rigidly (:attr:`move`). The heading is kept
    in [0, 360) deg."""

    start: tuple[float, float] = DEFAULT_TARGET_START
    heading_deg: float = DEFAULT_TARGET_HEADING_DEG

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", (float(self.start[0]), float(self.start[1])))
        object.__setattr__(self, "heading_deg", float(self.heading_deg) % 360.0)

    @property
    def move(self) -> PlanarMove:
        """The rigid move from the default curve to this one: a turn by heading - 90 deg about
        the default start, which then goes to :attr:`start`."""
        return PlanarMove(np.radians(self.heading_deg - DEFAULT_TARGET_HEADING_DEG), DEFAULT_TARGET_START,
                          self.start)

    @property
    def is_default(self) -> bool:
        """Whether this is the default curve."""
        return self.move.is_identity

    @property
    def end(self) -> np.ndarray:
        """The curve's end (x, y) m, shape (2,)."""
        return self.move.apply(np.array([target_x(TARGET_Y_END), TARGET_Y_END]))

    def describe(self) -> str:
        """``start (x, y) m, heading h deg`` for messages."""
        return f"start ({self.start[0]:.3f}, {self.start[1]:.3f}) m, heading {self.heading_deg:g} deg"


#: The default target (the paper's curve).
DEFAULT_PLACEMENT = TargetPlacement()


def _default_curve(n: int) -> np.ndarray:
    """The default sinusoid as ``n`` points (n, 2) (x, y m), uniform in y."""
    y = np.linspace(TARGET_Y_START, TARGET_Y_END, int(n))
    return np.column_stack([target_x(y), y])


def target_curve(n: int = _POLYLINE_SAMPLES, target: TargetPlacement | None = None) -> np.ndarray:
    """The target sinusoid as ``n`` points (n, 2) (x, y in m, base frame), uniform along its
    chord; ``target`` None: the default curve."""
    return (target or DEFAULT_PLACEMENT).move.apply(_default_curve(n))


def _arc_length_samples(curve: np.ndarray, n: int) -> np.ndarray:
    steps = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(steps)])
    return interp1d(s, curve, axis=0)(np.linspace(0.0, s[-1], n))


@dataclass(frozen=True)
class TargetGeometry:
    """A placed target curve, ready for the metrics (read-only arrays, m, base frame).

    Attributes
    ----------
    placement : TargetPlacement
    polyline : ndarray (8001, 2)
        The curve as a 0.03 mm polyline (exact point-to-curve distances).
    samples : ndarray (1000, 2)
        Points uniform in arc length (coverage and target error).
    length : float
        Arc length (m).
    polyline_tree, samples_tree : cKDTree
        Nearest-neighbour trees of ``polyline`` and ``samples``.
    """

    placement: TargetPlacement
    polyline: np.ndarray
    samples: np.ndarray
    length: float
    polyline_tree: cKDTree
    samples_tree: cKDTree


def _build_geometry(placement: TargetPlacement, polyline: np.ndarray, samples: np.ndarray) -> TargetGeometry:
    for array in (polyline, samples):
        array.setflags(write=False)
    length = float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
    return TargetGeometry(placement, polyline, samples, length, cKDTree(polyline), cKDTree(samples))


_DEFAULT_POLYLINE = _default_curve(_POLYLINE_SAMPLES)
_DEFAULT_GEOMETRY = _build_geometry(DEFAULT_PLACEMENT, _DEFAULT_POLYLINE,
                                    _arc_length_samples(_DEFAULT_POLYLINE, N_TARGET_SAMPLES))


@functools.lru_cache(maxsize=16)
def _placed_geometry(placement: TargetPlacement) -> TargetGeometry:
    move = placement.move
    return _build_geometry(placement, move.apply(_DEFAULT_GEOMETRY.polyline),
                           move.apply(_DEFAULT_GEOMETRY.samples))


def target_geometry(target: TargetPlacement | None = None) -> TargetGeometry:
    """The placed curve's polyline, samples, length and trees (None or the default: the paper's
    curve, built once at import; any other placement: the default's arrays moved rigidly,
    cached for the 16 most recent placements)."""
    if target is None or target.is_default:
        return _DEFAULT_GEOMETRY
    return _placed_geometry(target)


#: Target samples (1000, 2) uniform in arc length, for coverage and target_error (default curve).
TARGET_SAMPLES = _DEFAULT_GEOMETRY.samples
#: Arc length of the target curve (m); the same for every placement (a rigid move).
TARGET_LENGTH = _DEFAULT_GEOMETRY.length


def target_length(target: TargetPlacement | None = None) -> float:
    """Length (m) of the target sinusoid on the paper."""
    return target_geometry(target).length


def _paper_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper (x, y) corners of the paper sheet (m), each (2,)."""
    centre, half = np.asarray(PAPER_CENTRE), np.asarray(PAPER_SIZE) / 2
    return centre - half, centre + half


def _start_range(placement: TargetPlacement) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper (x, y) corners (m) of the starts that keep a curve of ``placement``'s
    heading on the paper (lower > upper on an axis: no start does)."""
    low, high = _paper_bounds()
    relative = TargetPlacement(DEFAULT_TARGET_START, placement.heading_deg).move.apply(_DEFAULT_POLYLINE)
    relative -= np.asarray(DEFAULT_TARGET_START)
    return low - relative.min(axis=0), high - relative.max(axis=0)


def validate_target_placement(start: object = None, heading_deg: object = None) -> TargetPlacement:
    """The reset options ``target_start`` ((2,) m; None: the default (0.65, 0.10)) and
    ``target_heading_deg`` (deg in [-360, 360]; None: 90) as a :class:`TargetPlacement`, or
    :class:`~envs.base.OptionError` naming the key.

    The whole curve (its 0.03 mm polyline) must lie on the paper sheet; the message of one
    that does not says where it leaves the sheet and which starts would fit at that heading.
    """
    xy = (DEFAULT_TARGET_START if start is None
          else check_vector("option 'target_start'", start, 2, error=OptionError))
    heading = (DEFAULT_TARGET_HEADING_DEG if heading_deg is None
               else check_number("option 'target_heading_deg'", heading_deg, minimum=-MAX_HEADING_DEG,
                                 maximum=MAX_HEADING_DEG, unit="deg", error=OptionError))
    placement = TargetPlacement((xy[0], xy[1]), heading)
    _check_on_paper(placement)
    return placement


def _check_on_paper(placement: TargetPlacement) -> None:
    """:class:`~envs.base.OptionError` if any point of the placed curve lies off the paper."""
    low, high = _paper_bounds()
    curve = placement.move.apply(_DEFAULT_POLYLINE)
    excess = np.maximum(low - curve, curve - high)              # (n, 2) m beyond the sheet (> 0)
    if excess.max() <= 0.0:
        return
    point, axis = np.unravel_index(int(np.argmax(excess)), excess.shape)
    edge = low[axis] if curve[point, axis] < low[axis] else high[axis]
    first, last = _start_range(placement)
    fits = (f"at this heading the start must lie in x [{first[0]:.4f}, {last[0]:.4f}] m and "
            f"y [{first[1]:.4f}, {last[1]:.4f}] m" if np.all(first <= last)
            else "no start fits it on the paper at this heading")
    raise OptionError(
        f"options 'target_start' = ({placement.start[0]:.4g}, {placement.start[1]:.4g}) m and "
        f"'target_heading_deg' = {placement.heading_deg:g}: the target curve leaves the paper (its point "
        f"({curve[point, 0]:.4f}, {curve[point, 1]:.4f}) m is {1e3 * excess[point, axis]:.1f} mm beyond the "
        f"sheet's edge {'xy'[axis]} = {edge:.4f} m); {fits}")


# ----------------------------------------------------------------------------- metrics
def _xy(points: np.ndarray) -> np.ndarray:
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] < 2:
        raise ValueError(f"points must have shape (n, 2) or (n, 3) (m, base frame), got {array.shape}")
    return array[:, :2]


def curve_distances(points: np.ndarray, target: TargetPlacement | None = None) -> np.ndarray:
    """Distance (m) of each point (n, 2 or 3; only x, y are used) to the target curve (``target``
    None: the default), shape (n,).

    Exact distance to the target polyline (0.03 mm segments; it deviates from the sinusoid by
    nanometres); beyond the curve's ends the distance is to the end point.
    """
    xy = _xy(points)
    if len(xy) == 0:
        return np.zeros(0)
    geometry = target_geometry(target)
    polyline = geometry.polyline
    _, nearest = geometry.polyline_tree.query(xy)
    best = np.linalg.norm(xy - polyline[nearest], axis=1)
    for first in (nearest - 1, nearest):  # the two segments around the nearest vertex
        ok = (first >= 0) & (first < len(polyline) - 1)
        a = polyline[np.clip(first, 0, len(polyline) - 2)]
        b = polyline[np.clip(first + 1, 1, len(polyline) - 1)]
        ab = b - a
        u = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        d = np.linalg.norm(xy - (a + u[:, None] * ab), axis=1)
        best = np.where(ok, np.minimum(best, d), best)
    return best


def curve_error(points: np.ndarray, target: TargetPlacement | None = None) -> float:
    """Mean distance (m) from the points (n, 2 or 3) to the target curve (``target`` None: the
    default); NaN for no points."""
    d = curve_distances(points, target)
    return float(d.mean()) if d.size else float("nan")


def target_error(points: np.ndarray, target: TargetPlacement | None = None) -> float:
    """Mean distance (m) from the target samples (uniform in arc length; ``target`` None: the
    default curve) to the nearest point; NaN for no points."""
    xy = _xy(points)
    if len(xy) == 0:
        return float("nan")
    d, _ = cKDTree(xy).query(target_geometry(target).samples)
    return float(d.mean())


def coverage(points: np.ndarray, tolerance: float = COVERAGE_TOLERANCE,
             target: TargetPlacement | None = None) -> float:
    """Fraction of the target samples (``target`` None: the default curve) within ``tolerance``
    (m) of some point (n, 2 or 3)."""
    xy = _xy(points)
    if len(xy) == 0:
        return 0.0
    d, _ = cKDTree(xy).query(target_geometry(target).samples, distance_upper_bound=tolerance)
    return float(np.mean(np.isfinite(d)))


def trace_points(path: np.ndarray, spacing: float = INK_SPACING) -> np.ndarray:
    """The ink a continuously touching pen would leave along ``path`` (T, 2 or 3): the first
    point, then every point at least ``spacing`` (m) from the last kept one; shape (n, 2)."""
    xy = _xy(path)
    if len(xy) == 0:
        return np.zeros((0, 2))
    kept = [xy[0]]
    last = xy[0]
    for point in xy[1:]:
        if (point[0] - last[0]) ** 2 + (point[1] - last[1]) ** 2 >= spacing * spacing:
            kept.append(point)
            last = point
    return np.array(kept)


def path_error(path: np.ndarray, target: TargetPlacement | None = None) -> float:
    """Ink error (m) of a tool or tip path (T, 2 or 3): ``curve_error(trace_points(path), target)``."""
    return curve_error(trace_points(path), target)


def mean_squared_jerk(t: np.ndarray, positions: np.ndarray, rate: float = 100.0) -> float:
    """Mean squared jerk (m^2/s^6) of a path: positions (T, d) at times t (T,) s are resampled
    linearly at ``rate`` Hz, jerk = third difference * rate^3, mean of its squared norm."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(positions, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if t.ndim != 1 or t.size != x.shape[0]:
        raise ValueError(f"t (T,) and positions (T, d) must match, got {t.shape} and {x.shape}")
    grid = np.arange(t[0], t[-1] + 0.5 / rate, 1.0 / rate)
    grid = grid[grid <= t[-1] + 1e-12]
    if grid.size < 4:
        raise ValueError(f"the path must span at least 3 samples at {rate} Hz")
    resampled = np.column_stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])])
    jerk = np.diff(resampled, n=3, axis=0) * rate ** 3
    return float(np.mean(np.sum(jerk ** 2, axis=1)))


def on_paper(xy: np.ndarray) -> np.ndarray:
    """Whether points (n, 2 or 3) lie over the paper sheet, shape (n,) bool."""
    xy = _xy(np.atleast_2d(xy))
    return ((np.abs(xy[:, 0] - PAPER_CENTRE[0]) <= PAPER_SIZE[0] / 2)
            & (np.abs(xy[:, 1] - PAPER_CENTRE[1]) <= PAPER_SIZE[1] / 2))


def is_touching(tip: np.ndarray) -> bool:
    """Whether a pen tip at ``tip`` (3,) m touches the paper: over the sheet, at most
    :data:`INK_TOLERANCE` above its surface and at most :data:`PEN_TRAVEL` below it."""
    return bool(-PEN_TRAVEL <= tip[2] - PAPER_Z <= INK_TOLERANCE
                and abs(tip[0] - PAPER_CENTRE[0]) <= PAPER_SIZE[0] / 2
                and abs(tip[1] - PAPER_CENTRE[1]) <= PAPER_SIZE[1] / 2)


# ----------------------------------------------------------------------------- references
def ideal_tool_path(duration: float = DRAW_DURATION, hold_start: float = HOLD_START,
                    hold_end: float = HOLD_END, dt: float = 0.001,
                    target: TargetPlacement | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ideal drawing as a tool-point path: times (T,) s from 0 and positions (T, 3) m.

    At rest at the curve's start for ``hold_start`` s, ``duration`` s along the curve (the
    default curve: y from 0.10 to 0.30 m with minimum-jerk progress; ``target``: that path
    moved rigidly with the curve), at rest at the end for ``hold_end`` s; the tool at
    :data:`DRAW_TOOL_Z` - :data:`PRESS_DEPTH` (tip pressed 1 mm into the paper).
    """
    total = hold_start + duration + hold_end
    t = np.linspace(0.0, total, int(round(total / dt)) + 1)
    y = TARGET_Y_START + (TARGET_Y_END - TARGET_Y_START) * minimum_jerk((t - hold_start) / duration)
    path = np.column_stack([target_x(y), y, np.full_like(y, DRAW_TOOL_Z - PRESS_DEPTH)])
    return t, (target or DEFAULT_PLACEMENT).move.apply(path)


def task_to_joint_reference(model: mujoco.MjModel, trajectory_xyz: Trajectory | tuple[np.ndarray, np.ndarray],
                            *, orientation: np.ndarray | None = GRIPPER_DOWN, stride: int = IK_STRIDE,
                            dt: float = 0.001, lead_in: float = LEAD_IN) -> Trajectory:
    """Joint reference (7 DOF, rad, sampled every ``dt`` s, from t = 0) for a task-space tool path.

    ``trajectory_xyz`` is a :class:`Trajectory` of tool-point positions (3 DOF, x, y, z in m,
    base frame; e.g. a GMM-DMP rollout of :func:`envs.demos_draw.draw_demonstrations`' task
    demos) or a tuple ``(t (T,) s, positions (T, 3) m)``. IK with the gripper pointing down
    every ``stride`` samples (the rest by joint-space spline and checked), then a cubic spline
    (:func:`envs.tasks.track.joint_reference_from_path`).

    A path that starts moving at t = 0 (a DMP rollout) gives a joint reference that does not
    start at rest: the cubic spline's not-a-knot end condition and the IK's null-space posture
    steps (taken only while the solver iterates) leave up to 0.02-0.05 rad/s and several rad/s^2
    at t = 0, which the tracker turns into a start-up jerk. The path is therefore solved with
    ``lead_in`` s at rest at its first point prepended, and that lead-in is cut off again
    (measured on a 3 s drawing: 0.020 -> 0.0014 rad/s at t = 0). Raises
    :class:`envs.robot.UnreachableTargetError` for a target out of reach.
    """
    if isinstance(trajectory_xyz, Trajectory):
        t, positions = trajectory_xyz.t, trajectory_xyz.q
    else:
        t, positions = (np.asarray(a, dtype=float) for a in trajectory_xyz)
    if positions.ndim != 2 or positions.shape[1] != 3 or t.shape != (positions.shape[0],) or t.size < 2:
        raise ValueError(f"the task-space path must be t (T,) and x, y, z positions (T, 3) with T >= 2; "
                         f"got {t.shape} and {positions.shape}")
    if not (np.isfinite(lead_in) and lead_in >= 0):
        raise ValueError(f"lead_in must be a number of s >= 0, got {lead_in!r}")
    step = float(np.median(np.diff(t)))
    n_lead = int(np.ceil(lead_in / step))
    t_full = np.concatenate([t[0] - step * np.arange(n_lead, 0, -1), t])
    path = np.concatenate([np.repeat(positions[:1], n_lead, axis=0), positions])
    full = joint_reference_from_path(model, t_full, path, orientation, dt=dt, stride=stride)
    first = int(np.argmin(np.abs(full.t - n_lead * step)))
    return Trajectory(full.t[first:] - full.t[first], full.q[first:], full.qd[first:], full.qdd[first:])


def _solve_ideal(model: mujoco.MjModel, duration: float, target: TargetPlacement) -> Trajectory:
    return task_to_joint_reference(model, ideal_tool_path(duration, target=target))


_ideal_references = ReferenceCache(_solve_ideal)


def ideal_reference(model: mujoco.MjModel, duration: float = DRAW_DURATION,
                    target: TargetPlacement | None = None) -> Trajectory:
    """Joint reference of :func:`ideal_tool_path` (of ``target``; None: the default curve) for
    ``model`` (cached per kinematic model and placement: shared, read-only arrays). Raises
    :class:`envs.robot.UnreachableTargetError` for a curve out of reach."""
    return _ideal_references(model, float(duration), target or DEFAULT_PLACEMENT)


# ----------------------------------------------------------------------------- scene
#: Name of the mocap body that carries the printed target curve (moved with the episode's target).
TARGET_BODY = "target"
#: Height of the printed target above the paper surface (m; visual, against z-fighting).
_TARGET_LIFT = 0.0002


def add_paper(spec: mujoco.MjSpec, target_segments: int = 60) -> None:
    """Add the paper sheet and the target curve printed on it (visual only, no collisions).

    The curve is ``target_segments`` grey capsules on the mocap body :data:`TARGET_BODY`, whose
    origin is the default curve's start (0.2 mm above the paper) and whose frame is the default
    curve's: :meth:`DrawTask.initialize_episode` moves and turns the body to the episode's
    :class:`TargetPlacement` (``data.mocap_pos`` / ``mocap_quat``), so the model stays the same.
    """
    spec.worldbody.add_geom(
        name="paper", type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[PAPER_SIZE[0] / 2, PAPER_SIZE[1] / 2, PAPER_THICKNESS / 2],
        pos=[PAPER_CENTRE[0], PAPER_CENTRE[1], PAPER_Z - PAPER_THICKNESS / 2],
        contype=0, conaffinity=0, rgba=_RGBA_PAPER)
    body = spec.worldbody.add_body(name=TARGET_BODY, mocap=True,
                                   pos=[*DEFAULT_TARGET_START, PAPER_Z + _TARGET_LIFT])
    points = target_curve(target_segments + 1) - np.asarray(DEFAULT_TARGET_START)   # in the body frame
    for k in range(target_segments):
        body.add_geom(
            name=f"target_{k}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.0008, 0, 0],
            fromto=[points[k, 0], points[k, 1], 0.0, points[k + 1, 0], points[k + 1, 1], 0.0],
            contype=0, conaffinity=0, rgba=_RGBA_TARGET)


def target_body_pose(target: TargetPlacement) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) m and orientation (4,) (w, x, y, z) of :data:`TARGET_BODY` for ``target``:
    at its start, turned by heading - 90 deg about the vertical."""
    half = 0.5 * target.move.angle
    position = np.array([target.start[0], target.start[1], PAPER_Z + _TARGET_LIFT])
    return position, np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


#: The pen stop's contact (MuJoCo's solref, solimp): stiffer than the default (0.02 s time constant)
#: so that a stiff arm pressing on it sinks a few mm at most, still stable at the 1 ms step (the
#: time constant is kept at >= 2 steps).
_STOP_SOLREF, _STOP_SOLIMP = (0.004, 1.0), (0.95, 0.99, 0.001, 0.5, 2.0)


def add_pen(spec: mujoco.MjSpec) -> None:
    """Add the pen to the hand: body ``pen`` at the tool point (gravcomp 0), site ``pen_tip``."""
    pen = spec.body("left_hand").add_body(name="pen", pos=[0.0, 0.0, TOOL_OFFSET])
    span = PEN_LENGTH + PEN_GRIP
    pen.mass = PEN_MASS
    pen.ipos = [0.0, 0.0, (PEN_LENGTH - PEN_GRIP) / 2]
    transverse = PEN_MASS * (span ** 2 / 12 + PEN_RADIUS ** 2 / 4)
    pen.inertia = [transverse, transverse, PEN_MASS * PEN_RADIUS ** 2 / 2]
    pen.explicitinertial = True
    pen.gravcomp = 0.0
    pen.add_geom(name="pen", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[PEN_RADIUS, 0, 0],
                 fromto=[0.0, 0.0, -PEN_GRIP, 0.0, 0.0, PEN_LENGTH - PEN_RADIUS],
                 contype=0, conaffinity=0, rgba=_RGBA_PEN)
    pen.add_site(name="pen_tip", pos=[0.0, 0.0, PEN_LENGTH], size=[0.002, 0, 0], rgba=[0.9, 0.1, 0.1, 1])
    # the end of the tip's travel: a sphere of the pen's radius whose bottom meets the table top
    # (PAPER_THICKNESS under the sheet's surface) when the tip is PEN_TRAVEL below that surface.
    # It collides with the table only (contype 1 meets the table's conaffinity 1; conaffinity 0:
    # no other contype reaches it), never while drawing at up to PEN_TRAVEL deep.
    stop_height = PEN_TRAVEL - PAPER_THICKNESS + PEN_RADIUS
    pen.add_geom(name="pen_stop", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PEN_RADIUS, 0, 0],
                 pos=[0.0, 0.0, PEN_LENGTH - stop_height], contype=1, conaffinity=0, condim=3, group=3,
                 rgba=[0.9, 0.1, 0.1, 0.0], priority=1, solref=list(_STOP_SOLREF), solimp=list(_STOP_SOLIMP))


def add_paper_camera(spec: mujoco.MjSpec) -> None:
    """Camera ``"paper"``: in front of the table, looking down at the sheet (robot at the top)."""
    spec.worldbody.add_camera(name="paper", pos=[1.0, 0.2, 0.6],
                              xyaxes=[0.0, 1.0, 0.0, -0.919, 0.0, 0.392])


# ----------------------------------------------------------------------------- the task
class DrawTask(Task):
    """Section V-B2: draw the target sinusoid on the paper with the pen (see the module docstring).

    Parameters
    ----------
    duration : float
        Drawing time (s) of the default reference (plus 0.2 s and 0.3 s at rest).
    coverage_weight : float
        Reward per unit of target coverage (the episode's coverage reward sums to this).
    stray_weight : float
        Penalty per metre of ink farther than 3 mm from the target.
    camera : str
        ``"overview"`` (default) or ``"paper"`` (looking down at the sheet).

    Reset options (both optional, validated by :func:`validate_target_placement`; the whole
    curve must lie on the paper): ``target_start`` ((2,) m, where the curve begins; default
    (0.65, 0.10)) and ``target_heading_deg`` (deg, the direction from the curve's start to its
    end, counter-clockwise from base +x seen from above; default 90, i.e. +y). The episode's
    curve is the default one moved rigidly there (:class:`TargetPlacement`): the printed
    target, the coverage reward and every ink metric use it. The default reference still draws
    the default curve, so pass a ``reference`` that draws the moved one (e.g. ``baxter-lfd
    retarget --move-to X,Y --heading-deg DEG`` or :func:`ideal_reference` with ``target``).
    """

    name = "draw"
    default_payload_mass = 0.0
    option_keys = ("target_start", "target_heading_deg")
    settle_time = 0.2

    def __init__(self, duration: float = DRAW_DURATION, *, coverage_weight: float = 1.0,
                 stray_weight: float = 5.0, contact_weight: float = 0.1, press_weight: float = 1.0,
                 success_coverage: float = 0.9, target_offset_range: float | None = None,
                 camera: str = "overview") -> None:
        self.duration = check_duration("duration", duration)
        self.coverage_weight = check_weight("coverage_weight", coverage_weight)
        self.stray_weight = check_weight("stray_weight", stray_weight)
        self.contact_weight = check_weight("contact_weight", contact_weight)
        self.press_weight = check_weight("press_weight", press_weight)
        self.success_coverage = check_number("success_coverage", success_coverage, minimum=0.0,
                                             strict_minimum=True, maximum=1.0)
        #: dm_control tolerance terms: the tip's height within the inking window (m), 0.1 at
        #: 20 mm outside it; its distance (m) from the target curve within the coverage
        #: tolerance, 0.1 at 20 mm beyond; the depth below the paper (m) within half the tip's
        #: travel, 0.1 at the travel's end where the pen stops (the press penalty is 1 minus that)
        self._on_paper = Tolerance((PAPER_Z - PEN_TRAVEL, PAPER_Z + INK_TOLERANCE), 0.02, "gaussian", 0.1)
        self._near_target = Tolerance((0.0, COVERAGE_TOLERANCE), 0.02, "gaussian", 0.1)
        self._within_travel = Tolerance((-math.inf, PEN_TRAVEL / 2), PEN_TRAVEL / 2, "gaussian", 0.1)
        self.target_offset_range = None
        if target_offset_range is not None:
            half = check_number("target_offset_range", target_offset_range, minimum=0.0, unit="m")
            start = np.asarray(DEFAULT_PLACEMENT.start, dtype=float)
            for dx in (-half, half):                # every curve of the square must lie on the paper
                for dy in (-half, half):
                    try:
                        validate_target_placement(start + [dx, dy], DEFAULT_PLACEMENT.heading_deg)
                    except OptionError:
                        raise InvalidInputError(f"target_offset_range {half:g} m: the target curve started "
                                                f"{half:g} m from its default start would leave the paper"
                                                ) from None
            self.target_offset_range = half
        self.camera = check_choice("camera", camera, ("overview", "paper"))
        self._tip_id = -1
        self._target_mocap = -1
        self.initialize_episode(None, None, {})

    # -- scene ---------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        super().build(spec)
        add_table(spec)
        add_paper(spec)
        add_pen(spec)
        add_paper_camera(spec)

    def bind(self, physics: BaxterPhysics) -> None:
        self._tip_id = mujoco.mj_name2id(physics.model, mujoco.mjtObj.mjOBJ_SITE, "pen_tip")
        if self._tip_id < 0:
            raise ValueError("the model has no site 'pen_tip'; was it built by DrawTask.build?")
        body = mujoco.mj_name2id(physics.model, mujoco.mjtObj.mjOBJ_BODY, TARGET_BODY)
        if body < 0 or physics.model.body_mocapid[body] < 0:
            raise ValueError(f"the model has no mocap body {TARGET_BODY!r}; was it built by DrawTask.build?")
        self._target_mocap = int(physics.model.body_mocapid[body])

    def default_reference(self, physics: BaxterPhysics) -> Trajectory:
        return ideal_reference(physics.model, self.duration)

    # -- state ---------------------------------------------------------------------------------
    def tip_position(self, physics: BaxterPhysics) -> np.ndarray:
        """Pen tip position (m, base frame), shape (3,), a copy."""
        return physics.data.site_xpos[self._tip_id].copy()

    @property
    def target(self) -> TargetPlacement:
        """The episode's target curve (set at reset)."""
        return self._geometry.placement

    def sample_options(self, rng: np.random.Generator) -> dict[str, Any]:
        """With ``target_offset_range``: the curve's start uniform in the square of that half
        width (m) around its default start (heading unchanged); otherwise nothing."""
        if self.target_offset_range is None:
            return {}
        offset = rng.uniform(-self.target_offset_range, self.target_offset_range, 2)
        return {"target_start": tuple(np.asarray(DEFAULT_PLACEMENT.start, dtype=float) + offset)}

    def check_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        if not options:
            return {}
        placement = validate_target_placement(options.get("target_start"), options.get("target_heading_deg"))
        return {"target_start": placement.start, "target_heading_deg": placement.heading_deg}

    def initialize_episode(self, physics: BaxterPhysics | None, rng: np.random.Generator | None,
                           options: dict[str, Any]) -> None:
        placement = (validate_target_placement(options.get("target_start"), options.get("target_heading_deg"))
                     if options else DEFAULT_PLACEMENT)
        self._geometry = target_geometry(placement)
        if physics is not None and self._target_mocap >= 0:
            position, quaternion = target_body_pose(placement)
            physics.data.mocap_pos[self._target_mocap] = position
            physics.data.mocap_quat[self._target_mocap] = quaternion
        self._ink: list[np.ndarray] = []
        self._stroke_start: list[bool] = []
        self._was_touching = False
        self._covered = np.zeros(N_TARGET_SAMPLES, dtype=bool)
        self._n_covered = 0              # = self._covered.sum()
        self._last_ink = (math.nan, math.nan)
        self._new_covered = 0
        self._new_stray = 0
        self._stray_points = 0
        self._contact_sum = 0.0          # sum over physics steps of dt on_paper near_target (s)
        self._press_sum = 0.0            # sum over physics steps of dt (1 - within_travel) (s)
        self._last_query: tuple[float, float, float] | None = None     # x, y (m) and its distance (m)
        self._max_depth = 0.0
        self._step_dt = 0.001
        self._last_time = 0.0

    @property
    def ink(self) -> np.ndarray:
        """The ink trace so far (n, 2): tip x, y in m, base frame."""
        return np.array(self._ink).reshape(-1, 2)

    def after_step(self, physics: BaxterPhysics, time: float) -> None:
        """Ink (see the module docstring) and the reward's accumulators, every physics step:
        new coverage and stray ink since the last :meth:`reward`, and the time integrals of the
        contact and press terms."""
        x, y, height = physics.data.site_xpos[self._tip_id].tolist()
        dt, self._last_time = time - self._last_time, time
        over_sheet = (abs(x - PAPER_CENTRE[0]) <= PAPER_SIZE[0] / 2
                      and abs(y - PAPER_CENTRE[1]) <= PAPER_SIZE[1] / 2)
        depth = PAPER_Z - height
        if over_sheet:
            if depth > self._max_depth:
                self._max_depth = depth
            if depth > PEN_TRAVEL / 2:
                self._press_sum += dt * (1.0 - self._within_travel(depth))
            on_paper = self._on_paper(height)
            if on_paper > 0.01:
                self._contact_sum += dt * on_paper * self._near_target(self._target_distance(x, y))
        touching = over_sheet and -PEN_TRAVEL <= -depth <= INK_TOLERANCE
        if touching:
            new_stroke = not self._was_touching
            if not new_stroke:
                last_x, last_y = self._last_ink
            if new_stroke or (x - last_x) ** 2 + (y - last_y) ** 2 >= INK_SPACING ** 2:
                point = np.array((x, y))
                self._ink.append(point)
                self._last_ink = (x, y)
                self._stroke_start.append(new_stroke)
                near = self._geometry.samples_tree.query_ball_point(point, COVERAGE_TOLERANCE)
                if near:
                    fresh = int(np.count_nonzero(~self._covered[near]))
                    self._new_covered += fresh
                    self._n_covered += fresh
                    self._covered[near] = True
                else:
                    self._new_stray += 1
                    self._stray_points += 1
        self._was_touching = touching

    # -- observation, reward, info -------------------------------------------------------------
    def observation_space(self) -> spaces.Box:
        low = np.array([-np.inf, -np.inf, -np.inf, 0.0])
        high = np.array([np.inf, np.inf, np.inf, 1.0])
        return spaces.Box(low, high, dtype=np.float64)

    def observation(self, physics: BaxterPhysics) -> np.ndarray:
        tip = physics.data.site_xpos[self._tip_id]
        return np.array([tip[0], tip[1], tip[2], 1.0 if is_touching(tip) else 0.0])

    def _target_distance(self, x: float, y: float) -> float:
        """Distance (m) from the tip's (x, y) (m) to the nearest target sample, queried again only
        once the tip has moved :data:`INK_SPACING` / 2 from where it was last queried (a KD-tree
        query costs ~15 us; the term then lags the tip by at most 0.25 mm)."""
        last = self._last_query
        if last is None or (x - last[0]) ** 2 + (y - last[1]) ** 2 > (INK_SPACING / 2) ** 2:
            self._last_query = (x, y, float(self._geometry.samples_tree.query((x, y))[0]))
        return self._last_query[2]

    def reward(self, physics: BaxterPhysics) -> tuple[float, dict[str, float]]:
        """The terms since the last call (they sum to the reward; module docstring), and they
        restart: ``coverage``, ``stray``, ``contact``, ``press``."""
        terms = {"coverage": self.coverage_weight * self._new_covered / N_TARGET_SAMPLES,
                 "stray": -self.stray_weight * INK_SPACING * self._new_stray,
                 "contact": self.contact_weight * self._contact_sum,
                 "press": -self.press_weight * self._press_sum}
        self._new_covered = self._new_stray = 0
        self._contact_sum = self._press_sum = 0.0
        return float(sum(terms.values())), terms

    def progress(self, physics: BaxterPhysics) -> dict[str, float]:
        """The target's ``coverage`` so far and the ``stray`` share of the ink points."""
        return {"coverage": self._n_covered / N_TARGET_SAMPLES,
                "stray": self._stray_points / len(self._ink) if self._ink else 0.0}

    def success(self, physics: BaxterPhysics) -> bool:
        """At least ``success_coverage`` of the target covered, with at most 10 % of the ink
        points farther than the coverage tolerance from it."""
        return bool(self._n_covered >= self.success_coverage * N_TARGET_SAMPLES
                    and self._stray_points <= 0.1 * max(len(self._ink), 1))

    def info(self, physics: BaxterPhysics) -> dict[str, Any]:
        ink = self.ink
        starts = np.array(self._stroke_start, dtype=bool)
        steps = np.linalg.norm(np.diff(ink, axis=0), axis=1) if len(ink) > 1 else np.zeros(0)
        length = float(steps[~starts[1:]].sum()) if steps.size else 0.0
        target = self.target
        return {"ink_points": len(ink), "ink_error": curve_error(ink, target),
                "target_error": target_error(ink, target),
                "ink_coverage": float(self._covered.mean()), "ink_length": length,
                "ink_strokes": int(starts.sum()), "max_depth": self._max_depth,
                "target_start": np.array(target.start), "target_heading_deg": target.heading_deg}

    checks = {"ink_error_below_demos": "mean ink distance from the sinusoid below the demonstrations' (and "
                                       "at least MIN_INK_LENGTH of the curve's length drawn)",
              "smoother_than_demos": "mean squared jerk of the drawn x-y path below the demonstrations'"}

    def outcome(self, physics: BaxterPhysics, log: EpisodeLog) -> dict[str, Any]:
        """:meth:`info` plus ``drawn_jerk`` (mean squared jerk of the tool's x-y path, m^2/s^6;
        NaN for fewer than 11 samples) and ``ink_length_share`` (ink length / the curve's)."""
        out = {"ink": self.ink, **self.info(physics)}
        tool = log.extras.get("tool_pos")
        out["drawn_jerk"] = (mean_squared_jerk(log.t, tool[:, :2]) if tool is not None and len(log.t) > 10
                             else float("nan"))
        out["ink_length_share"] = out["ink_length"] / self._geometry.length
        return out

    def describe(self, outcome: Mapping[str, Any]) -> str:
        if outcome.get("ink_error") is None:
            return "no ink"
        coverage = 100 * float(outcome.get("ink_coverage", 0))
        return f"ink {1e3 * outcome['ink_error']:.2f} mm, {coverage:.3g}% covered"

    def check(self, name: str, wanted: Any, outcome: Mapping[str, Any],
              demo_stats: Mapping[str, float] | None = None) -> TaskCheck:
        if name not in self.checks:
            return super().check(name, wanted, outcome, demo_stats)
        key, demo_key = (("ink_error", "demo_ink_error") if name == "ink_error_below_demos"
                         else ("drawn_jerk", "demo_jerk"))
        value = outcome.get(key)
        value = float("nan") if value is None else float(value)
        threshold = float(demo_stats[demo_key]) if demo_stats else float("nan")
        achieved, note = bool(value < threshold), ""
        if name == "ink_error_below_demos":          # a short stroke near the curve is not a drawing
            share = float(outcome.get("ink_length_share", 0.0))
            if share < MIN_INK_LENGTH:
                achieved = False
                length = self._geometry.length
                note = (f"ink only {1e3 * share * length:.0f} mm long, the curve needs "
                        f"{1e3 * MIN_INK_LENGTH * length:.0f} mm")
        return TaskCheck(value, threshold, achieved == bool(wanted), note)

    # -- rendering -----------------------------------------------------------------------------
    def decorate_scene(self, scene: mujoco.MjvScene, width: float = 0.0012, max_segments: int = 1500) -> None:
        """Add the ink trace to a rendering scene as thin blue capsules on the paper."""
        ink = self.ink
        if len(ink) < 2:
            return
        starts = np.array(self._stroke_start, dtype=bool)
        every = max(int(np.ceil((len(ink) - 1) / max_segments)), 1)
        keep = np.unique(np.concatenate([np.arange(0, len(ink), every), [len(ink) - 1],
                                         np.flatnonzero(starts), np.flatnonzero(starts) - 1]))
        keep = keep[keep >= 0]
        z = PAPER_Z + 0.0004
        for a, b in zip(keep[:-1], keep[1:], strict=True):
            if starts[a + 1:b + 1].any() or scene.ngeom >= scene.maxgeom:
                continue
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                                np.eye(3).ravel(), _RGBA_INK)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, width,
                                 np.array([ink[a, 0], ink[a, 1], z]), np.array([ink[b, 0], ink[b, 1], z]))
            scene.ngeom += 1
