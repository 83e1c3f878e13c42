"""``BaxterTrack-v0``: the section V-A controller test (see :mod:`envs.tasks.track`)."""

from __future__ import annotations

from .base import BaxterEnv
from .tasks.track import CIRCLE_DURATION, TrackTask


class BaxterTrackEnv(BaxterEnv):
    """Track the circle's joint reference with a 0.94 kg payload the controller is not told about.

    Spaces, options and units: see :mod:`envs.base`. ``duration`` (s) sets the
    default reference's length (20 s: five laps of the 4 s circle). The reward
    (:mod:`envs.tasks.track`) is 1 on the reference and falls off over ``band`` (rad), weighed
    by the torque with ``control_weight``; ``info["is_success"]``: every joint within the band.
    """

    #: ``duration`` is the episode's length (the circle repeats for as long as asked), so
    #: :func:`dmp_pipeline.control.evaluate_tracking` builds the env with its episode length.
    duration_is_episode = True

    def __init__(self, *, duration: float = CIRCLE_DURATION, band: float = 0.04, control_weight: float = 0.2,
                 **kwargs) -> None:
        super().__init__(TrackTask(duration, band=band, control_weight=control_weight), **kwargs)
