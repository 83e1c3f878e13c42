"""``BaxterPour-v0``: the section V-B1 pouring task (see :mod:`envs.tasks.pour`)."""

from __future__ import annotations

from .base import BaxterEnv
from .tasks.pour import DEFAULT_N_SPHERES, DEMONSTRATED_CUP, POUR_DURATION, PourTask


class BaxterPourEnv(BaxterEnv):
    """Pour the water spheres from the container in the left gripper into the cup on the table.

    Spaces, options and units: see :mod:`envs.base`. The task's own reset option is
    ``cup_pos`` ((3,) m, base frame, z = the table top -0.22; a cup off the table raises
    :class:`envs.base.OptionError`); defaults :data:`envs.tasks.pour.DEMONSTRATED_CUP` and
    :data:`envs.tasks.pour.OTHER_CUP`. The ``task`` observation entry, float64, shape (8,):

    ===== ======== ===== ============================================================
    index name     unit  meaning
    ===== ======== ===== ============================================================
    0-2   tool     m     tool point = container centre (base frame)
    3-5   cup      m     centre of the cup's bottom (base frame)
    6     tilt     rad   container axis to the vertical, [0, pi] (0 upright)
    7     poured   -     share of the spheres in the cup, [0, 1]
    ===== ======== ===== ============================================================

    The reward (:class:`envs.tasks.pour.PourTask`: poured, over the cup, tilted, minus spilled;
    weights and an optional termination on spill as keyword arguments) and its terms are in
    ``info`` at every step with ``is_success`` (90 % poured); ``info`` at reset
    and at the episode's end also holds ``poured``, ``spilled``, ``remaining`` (shares summing to
    1), ``n_spheres`` and ``cup_pos``. Payload default 0 kg (the 0.08 kg container and the
    water are bodies of their own, not gravity-compensated). An episode lasts the
    reference's duration plus ``settle_time``; the default reference is the nominal pour
    (:func:`envs.tasks.pour.nominal_reference`, 4.3 s).

    Parameters
    ----------
    n_spheres : int
        Number of water spheres (radius 6 mm), default 24.
    duration : float
        Motion time (s) of the default reference (the nominal pour), default 4.
    settle_time : float
        Seconds past the reference's end, default 1.5.
    cup_pos : (3,) floats
        Cup position when ``reset`` gets none, default ``DEMONSTRATED_CUP``.
    camera : {"overview", "pour"}
        Camera of ``render()``: the whole arm, or a close-up of the cup and the container.
    **kwargs
        Passed to :class:`envs.base.BaxterEnv` (``render_mode``, ``render_size``, ...).
    """

    def __init__(self, *, n_spheres: int = DEFAULT_N_SPHERES, duration: float = POUR_DURATION,
                 settle_time: float = 1.5, cup_pos: tuple[float, float, float] = DEMONSTRATED_CUP,
                 camera: str = "overview", poured_weight: float = 1.0, over_cup_weight: float = 0.1,
                 tilt_weight: float = 0.1, spill_weight: float = 1.0, spill_termination: float | None = None,
                 success_poured: float = 0.9, cup_range: float | None = None, **kwargs) -> None:
        super().__init__(PourTask(n_spheres, duration=duration, settle_time=settle_time, cup_pos=cup_pos,
                                  camera=camera, poured_weight=poured_weight, over_cup_weight=over_cup_weight,
                                  tilt_weight=tilt_weight, spill_weight=spill_weight,
                                  spill_termination=spill_termination, success_poured=success_poured,
                                  cup_range=cup_range),
                         **kwargs)
