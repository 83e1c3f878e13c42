"""``BaxterTrack-v0``: the section V-A controller test (see :mod:`envs.tasks.track`)."""

from __future__ import annotations

from .base import BaxterEnv
from .tasks.track import CIRCLE_DURATION, TrackTask


class BaxterTrackEnv(BaxterEnv):
    """Track the circle's joint reference with a 0.94 kg payload the controller is not told about.

    Spaces, options and units: see :mod:`envs.base`. ``duration`` (s) sets the
    default reference's length (20 s: five laps of the 4 s circle). The reward
    is 0 (the task is an evaluation; metrics come from the tracking error).
    """

    #: ``duration`` is the episode's length (the circle repeats for as long as asked), so
    #: :func:`dmp_pipeline.control.evaluate_tracking` builds the env with its episode length.
    duration_is_episode = True

    def __init__(self, *, duration: float = CIRCLE_DURATION, **kwargs) -> None:
        super().__init__(TrackTask(duration), **kwargs)
