"""Cheap wrappers for agents: normalised actions, float32 and flat observations.

Every wrapper here is a :class:`gymnasium.utils.RecordConstructorArgs`, so the spec of a wrapped
environment recreates it with its wrappers: ``gym.make(wrapped.spec)``. Their arguments are
recorded as plain values (a dtype as its name, ``"float32"``), so ``wrapped.spec.to_json()``
works too.

=========================== ======================================================= ==========
wrapper                     what it does                                            call (us)
=========================== ======================================================= ==========
:class:`NormalizedTorque`   action in [-1, 1]^7 -> joint torques (7,) in N·m        2.1 (3.8)
:class:`FlatObservation`    the Dict observation as one flat vector in the order    2.2 (13.5)
                            of ``gymnasium.spaces.flatten``, float64 or float32
:class:`Float32Observation` every Box of the observation as float32                 3.7
=========================== ======================================================= ==========

"call" is the wrapper's own ``torque`` / ``observation`` call on BaxterTrack-v0's action and
observation (in brackets: this module's ``NormalizedTorque`` before issue 14, and gymnasium's
``FlattenObservation``). Per step in a loop (``python benchmarks/bench_envs.py --wrappers``,
2 cores; ``env.unwrapped.step`` took 32-35 us there), ``NormalizedTorque`` adds ~5 us to
``gym.make``'s env (the old one ~10 us), ``FlatObservation`` ~6.5 us on top of it and
gymnasium's ``FlattenObservation`` ~24.5 us.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .base import ActionError

_NDARRAY = np.ndarray
#: the dtypes of the usual action (NumPy's dtype objects of these are singletons)
_FLOAT32, _FLOAT64 = np.dtype(np.float32), np.dtype(np.float64)


def _float_dtype(dtype: Any, name: str) -> np.dtype:
    """``dtype`` as a NumPy float dtype (float16/32/64), or ``ValueError`` naming ``name``."""
    try:
        checked = np.dtype(dtype)
    except TypeError:
        checked = None
    if checked is None or checked.kind != "f":
        raise ValueError(f"{name} must be a float dtype such as 'float32' or 'float64', got {dtype!r}")
    return checked


class NormalizedTorque(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Rescale the action from [-1, 1]^7 to joint torques in N·m: tau = a * effort_limit.

    For RL agents (e.g. stable-baselines3's PPO), which assume a symmetric unit box.

    Parameters
    ----------
    env : gym.Env
        An environment with a symmetric ``Box(-effort, effort)`` action space (N·m), e.g. any
        Baxter environment (shape (7,), effort 50, 50, 50, 50, 15, 15, 15 N·m).
    dtype : float dtype, default "float32"
        The dtype of the normalised action space ``Box(-1, 1, shape)``. Any float or integer
        array (or list) of the right shape is accepted whatever this says.

    The torque passed on is a new float64 array, ``shape`` of the env's action, N·m. Values
    outside [-1, 1] are clipped (so ±inf gives ±effort); NaN is passed on as NaN, which the
    Baxter environments refuse (:class:`envs.base.ActionError`). Another shape, or anything
    that is not numbers, raises :class:`envs.base.ActionError` (a ``ValueError``).
    ``wrapper.torque(a)`` gives the torque an action stands for.

    Speed: a float32 or float64 array of the right shape within [-1, 1] (what an agent usually
    sends; stable-baselines3 clips its actions to the space) costs ~2.1 us (a bounds check on a
    list of its values and one multiplication; ``np.clip`` alone costs ~2.5 us); other actions
    are clipped by ``np.clip`` (~5.4 us).
    """

    def __init__(self, env: gym.Env, dtype: Any = "float32") -> None:
        checked = _float_dtype(dtype, "NormalizedTorque dtype")
        gym.utils.RecordConstructorArgs.__init__(self, dtype=checked.name)
        gym.ActionWrapper.__init__(self, env)
        box = env.action_space
        if not isinstance(box, spaces.Box) or not np.allclose(box.low, -box.high):
            raise ValueError("NormalizedTorque needs a symmetric Box action space")
        #: the effort limits (N·m), shape of the action
        self._scale = box.high.astype(np.float64)
        self._shape = box.shape
        self.action_space = spaces.Box(-1.0, 1.0, box.shape, dtype=checked)

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        """Step the env with the torque (N·m) of the normalised ``action`` (see :meth:`torque`)."""
        return self.env.step(self.torque(action))

    def action(self, action: np.ndarray) -> np.ndarray:
        """Gymnasium's hook: the torque (N·m) for ``action`` (see :meth:`torque`)."""
        return self.torque(action)

    def torque(self, action: np.ndarray) -> np.ndarray:
        """Torque (N·m, float64, the env's action shape, (7,)) for a normalised action (7,).

        Out-of-range values are clipped to [-1, 1]; NaN stays NaN."""
        if type(action) is _NDARRAY and action.shape == self._shape:
            dtype = action.dtype
            # max(map(abs, ...)) of a list with NaN may skip the NaN; then no value needs
            # clipping and the product keeps the NaN anyway
            if (dtype is _FLOAT32 or dtype is _FLOAT64) and max(map(abs, action.tolist()), default=0.0) <= 1.0:
                return action * self._scale
        return self._clipped(action) * self._scale

    def _clipped(self, action: Any) -> np.ndarray:
        """``action`` as float64 clipped to [-1, 1] (NaN kept), or :class:`ActionError`."""
        try:
            array = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            text = " ".join(repr(action).split())
            raise ActionError(f"normalised action must be numbers in [-1, 1] of shape {self._shape}, got "
                              f"{text[:80] + '...' if len(text) > 80 else text}") from None
        if array.shape != self._shape:
            raise ActionError(f"normalised action must have shape {self._shape}, got {array.shape}")
        return np.clip(array, -1.0, 1.0)


# ----------------------------------------------------------------------------- observations
def _float_space(space: spaces.Space, dtype: np.dtype) -> spaces.Space:
    """``space`` with every Box (also inside a Dict) of ``dtype``; bounds rounded to ``dtype``
    (rounding is monotonic, so a value within the old bounds is within the new ones)."""
    if isinstance(space, spaces.Box):
        return spaces.Box(space.low.astype(dtype), space.high.astype(dtype), space.shape, dtype=dtype)
    if isinstance(space, spaces.Dict):
        return spaces.Dict({key: _float_space(sub, dtype) for key, sub in space.spaces.items()})
    raise ValueError(f"Float32Observation needs a Box or a Dict of Boxes, got {type(space).__name__}")


class Float32Observation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """The observation with every array as float32 (units and shapes unchanged).

    For agents and replay buffers that store float32: the Baxter environments' ``Dict``
    observation (``qpos`` (7,) rad, ``qvel`` (7,) rad/s, ``q_ref`` (7,) rad, ``qd_ref`` (7,)
    rad/s, ``qdd_ref`` (7,) rad/s², ``time`` (1,) s, ``task`` (n,), see :mod:`envs.base`)
    becomes the same dict of float32 arrays, and the observation space the same ``Dict`` of
    float32 ``Box`` es (bounds rounded to float32). A Box observation becomes a float32 array.
    Works on a Box or a Dict (nested too) of Boxes; anything else raises ``ValueError``.
    Cost: ~0.5 us per entry (~3.7 us a step for the Baxter observation).
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        self.observation_space = _float_space(env.observation_space, _FLOAT32)
        self._nested = isinstance(env.observation_space, spaces.Dict) and any(
            not isinstance(sub, spaces.Box) for sub in env.observation_space.spaces.values())

    def observation(self, observation: Any) -> Any:
        """``observation`` (a dict of arrays, or an array) with float32 arrays (new ones)."""
        if isinstance(observation, dict):
            if not self._nested:
                try:
                    return {key: value.astype(np.float32) for key, value in observation.items()}
                except AttributeError:                      # an entry that is not an array
                    pass
            return _as_float32(observation)
        return np.array(observation, dtype=np.float32)


def _as_float32(observation: Any) -> Any:
    """A (nested) dict of arrays, or an array, as new float32 arrays."""
    if isinstance(observation, dict):
        return {key: _as_float32(value) for key, value in observation.items()}
    return np.array(observation, dtype=np.float32)


class FlatObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """The observation as one flat vector: a cheap ``gymnasium.wrappers.FlattenObservation``.

    The vector is exactly ``gymnasium.spaces.flatten(env.observation_space, obs)`` (the Dict
    space's key order, which Gymnasium sorts: for the Baxter environments ``q_ref`` (7,) rad,
    ``qd_ref`` (7,) rad/s, ``qdd_ref`` (7,) rad/s², ``qpos`` (7,) rad, ``qvel`` (7,) rad/s,
    ``task`` (n,), ``time`` (1,) s: shape (36 + n,)), cast to ``dtype``; the observation space
    is ``gymnasium.spaces.flatten_space`` of the env's, its bounds cast to ``dtype``.

    Parameters
    ----------
    env : gym.Env
        An environment with a Dict (of Boxes, for the fast path) or Box observation space.
    dtype : float dtype or None, default None
        The vector's dtype; None keeps that of ``flatten_space`` (float64 for Baxter), so the
        vector equals ``spaces.flatten``'s bit for bit. ``"float32"`` gives the same values
        rounded to float32 in the same single copy.

    Cost: one ``np.concatenate`` (~2.2 us a step for the Baxter observation, against ~13.5 us
    for ``FlattenObservation``). Any other space (a Dict with other entries than Boxes, or Boxes of
    mixed dtypes) is flattened by ``spaces.flatten`` (then cast), as ``FlattenObservation`` does.
    """

    def __init__(self, env: gym.Env, dtype: Any = None) -> None:
        flat_space = spaces.flatten_space(env.observation_space)
        checked = flat_space.dtype if dtype is None else _float_dtype(dtype, "FlatObservation dtype")
        gym.utils.RecordConstructorArgs.__init__(self, dtype=None if dtype is None else checked.name)
        gym.ObservationWrapper.__init__(self, env)
        self._dtype = dtype = np.dtype(checked)
        self.observation_space = spaces.Box(flat_space.low.astype(dtype), flat_space.high.astype(dtype),
                                            flat_space.shape, dtype=dtype)
        source = env.observation_space
        self._keys: tuple[str, ...] | None = None
        #: keys of the entries that are not 1-D (raveled before the concatenation)
        self._ravel: frozenset[str] = frozenset()
        # the one concatenation equals spaces.flatten (which casts every entry to its Box's dtype,
        # then concatenates) when every Box has the flat dtype and ``dtype`` is no wider
        boxes = isinstance(source, spaces.Dict) and all(
            isinstance(sub, spaces.Box) and sub.dtype == flat_space.dtype for sub in source.spaces.values())
        if boxes and np.can_cast(self._dtype, flat_space.dtype, casting="safe"):
            self._keys = tuple(source.spaces)
            self._ravel = frozenset(key for key, sub in source.spaces.items() if len(sub.shape) != 1)

    def observation(self, observation: Any) -> np.ndarray:
        """The flat vector (new, ``observation_space.shape``, ``dtype``) of ``observation``."""
        keys = self._keys
        if keys is not None:
            if self._ravel:
                parts = [np.ravel(observation[key]) if key in self._ravel else observation[key] for key in keys]
            else:
                parts = [observation[key] for key in keys]
            return np.concatenate(parts, dtype=self._dtype)
        return np.asarray(spaces.flatten(self.env.observation_space, observation), dtype=self._dtype)
