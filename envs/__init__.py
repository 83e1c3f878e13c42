"""Baxter in MuJoCo and the paper's tasks as Gymnasium environments (torque actions).

Importing this package registers:

* ``BaxterTrack-v0``: the circle with an unknown payload (section V-A),
* ``BaxterPour-v0``: pouring spheres into a cup (section V-B1),
* ``BaxterDraw-v0``: drawing a sinusoid on paper (section V-B2).

``gym.make("envs:BaxterTrack-v0")`` imports the package and makes the env.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENVIRONMENTS = {
    "BaxterTrack-v0": ("envs.track:BaxterTrackEnv", "track the circle with an unknown 0.94 kg payload"),
    "BaxterPour-v0": ("envs.pour:BaxterPourEnv", "pour spheres from the held container into a cup"),
    "BaxterDraw-v0": ("envs.draw:BaxterDrawEnv", "draw a sinusoid on paper with a held pen"),
}

for _env_id, (_entry_point, _summary) in ENVIRONMENTS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point)
