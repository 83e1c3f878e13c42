"""``BaxterDraw-v0``: the section V-B2 drawing task (see :mod:`envs.tasks.draw`)."""

from __future__ import annotations

from .base import BaxterEnv
from .tasks.draw import DRAW_DURATION, DrawTask


class BaxterDrawEnv(BaxterEnv):
    """Draw the target sinusoid on the paper with a pen held in the left gripper.

    Spaces, options and units: see :mod:`envs.base`; the ``task`` observation entry is
    (4,) float64: pen tip x, y, z (m, base frame) and touching (1.0 / 0.0). The reward has
    the terms ``coverage``, ``stray``, ``contact`` and ``press`` (see :mod:`envs.tasks.draw`),
    in ``info`` at every step with ``is_success``. At the episode's end
    ``info`` holds ``ink_points``, ``ink_error`` (m), ``target_error`` (m),
    ``ink_coverage``, ``ink_length`` (m), ``ink_strokes``, ``max_depth`` (m) and the target's
    ``target_start`` ((2,) m) and ``target_heading_deg`` (deg).
    Payload default 0 kg (the 10 g pen is modelled as its own body).

    Reset options of the task: ``target_start`` ((2,) m, default (0.65, 0.10)) and
    ``target_heading_deg`` (deg, counter-clockwise from base +x, default 90) move the target
    curve rigidly on the paper (it must stay on the sheet); the default reference still draws
    the default curve (see :class:`envs.tasks.draw.DrawTask`).

    Parameters
    ----------
    duration : float
        Drawing time (s) of the default reference (the ideal curve), default 6.
    coverage_weight, stray_weight, contact_weight, press_weight : float
        Reward weights (per unit coverage; per metre of stray ink; per second on the paper near
        the target; per second pressed hard on the sheet), default 1, 5, 0.1 and 1.
    success_coverage : float
        Coverage of ``info["is_success"]``, default 0.9.
    target_offset_range : float, optional
        Task variation: at every reset the target curve starts uniformly in the square of this
        half width (m) around its default start (the whole curve on the paper), unless ``reset``
        gets ``target_start``.
    camera : {"overview", "paper"}
        Camera of ``render()``; the ink is drawn into the rendered scene.
    **kwargs
        Passed to :class:`envs.base.BaxterEnv` (``render_mode``, ``render_size``, ...).
    """

    def __init__(self, *, duration: float = DRAW_DURATION, coverage_weight: float = 1.0,
                 stray_weight: float = 5.0, contact_weight: float = 0.1, press_weight: float = 1.0,
                 success_coverage: float = 0.9, target_offset_range: float | None = None,
                 camera: str = "overview", **kwargs) -> None:
        super().__init__(DrawTask(duration, coverage_weight=coverage_weight, stray_weight=stray_weight,
                                  contact_weight=contact_weight, press_weight=press_weight,
                                  success_coverage=success_coverage, target_offset_range=target_offset_range,
                                  camera=camera), **kwargs)
