"""Tests of where spilled water goes in BaxterPour-v0: the floor collides, spheres that land on the
table or the floor come to rest, and ``info`` says where the spill went.

Each test runs at most one episode (24 spheres, ~2 s) or 1-1.5 s of simulated time.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from envs.pour import BaxterPourEnv
from envs.replay import ReplayController
from envs.robot.baxter import ROBOT_CONAFFINITY, ROBOT_CONTYPE
from envs.tasks.base import FLOOR_Z, TABLE_CENTRE, TABLE_HALF, TABLE_TOP_Z
from envs.tasks.pour import (
    DEMONSTRATED_CUP,
    LANDING_GEOMS,
    SPHERE_RADIUS,
    spill_places,
    spill_spread,
)

#: A cup on the table far (0.5 m) from where the nominal pour's water lands, so the pour misses it.
FAR_CUP = (0.55, 0.65, TABLE_TOP_Z)
#: Bound of a missed pour's spread: every sphere ends within this horizontal distance (m) of the
#: table's footprint (measured: all 24 on the table, within 0.07 m of where the stream lands).
SPILL_BOUND = 0.25
#: A sphere is at rest below this speed (m/s).
REST_SPEED = 1e-3
#: Height of a sphere's centre resting on the table top (m).
ON_TABLE_Z = TABLE_TOP_Z + SPHERE_RADIUS
SPILL_SHARES = ("spilled_on_table", "spilled_on_floor", "spilled_elsewhere")
SPILL_KEYS = (*SPILL_SHARES, "spill_max_distance", "spill_mean_distance")


@pytest.fixture(scope="module")
def pour_env():
    """The pouring environment with the default 24 spheres."""
    env = BaxterPourEnv()
    yield env
    env.close()


def run_episode(env: BaxterPourEnv, options: dict | None = None) -> tuple[dict, float, dict]:
    """The nominal pour tracked to the episode's end: (last observation, last reward, last info)."""
    obs, _ = env.reset(seed=0, options=options or {})
    controller = ReplayController(env.physics)
    while True:
        obs, reward, terminated, truncated, info = env.step(controller.step(obs))
        if terminated or truncated:
            return obs, reward, info


def place_spheres(env: BaxterPourEnv, positions: np.ndarray, velocities: np.ndarray) -> None:
    """Put the spheres' centres at ``positions`` (n, 3) m with linear velocities ``velocities`` (n, 3) m/s."""
    task = env.task   # its (n, 7) and (n, 6) views of the spheres' qpos and qvel
    task._qpos[:, :3] = positions
    task._qpos[:, 3:] = (1.0, 0.0, 0.0, 0.0)
    task._qvel[:] = 0.0
    task._qvel[:, :3] = velocities
    mujoco.mj_forward(env.model, env.data)


def dropped_grid(n: int, height: float) -> np.ndarray:
    """Centres (n, 3) m of ``n`` spheres in a 4-wide grid (5 cm pitch) ``height`` m above the table,
    over its part at x 0.5-0.65, y -0.2-0.05, away from the arm, the cup and the table's edges."""
    k = np.arange(n)
    return np.column_stack([0.5 + 0.05 * (k % 4), -0.2 + 0.05 * (k // 4), np.full(n, ON_TABLE_Z + height)])


def distance_outside_table(xy: np.ndarray) -> np.ndarray:
    """Horizontal distance (n,) m of the points ``xy`` (n, 2) from the table's footprint (0 over it)."""
    outside = np.maximum(np.abs(xy - np.asarray(TABLE_CENTRE)) - np.asarray(TABLE_HALF), 0.0)
    return np.linalg.norm(outside, axis=1)


def sphere_speeds(env: BaxterPourEnv) -> np.ndarray:
    """Linear speeds (n,) m/s of the spheres."""
    return np.linalg.norm(env.task._qvel[:, :3], axis=1)


def assert_spill_info_consistent(info: dict, n_spheres: int) -> None:
    """The shares sum to 1, the spill's shares to the spilled share, each a whole number of spheres."""
    assert info["poured"] + info["spilled"] + info["remaining"] == pytest.approx(1.0)
    assert sum(info[key] for key in SPILL_SHARES) == pytest.approx(info["spilled"])
    for key in ("poured", "spilled", "remaining", *SPILL_SHARES):
        count = info[key] * n_spheres
        assert count == pytest.approx(round(count)) and 0 <= round(count) <= n_spheres
    for key in SPILL_KEYS:
        assert type(info[key]) is float
    assert 0.0 <= info["spill_mean_distance"] <= info["spill_max_distance"]


# ----------------------------------------------------------------------------- the scene
def test_the_floor_collides_with_the_water_and_not_with_the_robot(pour_env):
    model = pour_env.model
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    water = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "water_00")

    def collide(a_type: int, a_affinity: int, b_type: int, b_affinity: int) -> bool:
        return bool(a_type & b_affinity or b_type & a_affinity)

    floor_bits = (int(model.geom_contype[floor]), int(model.geom_conaffinity[floor]))
    assert model.geom_pos[floor][2] == FLOOR_Z
    assert collide(*floor_bits, int(model.geom_contype[water]), int(model.geom_conaffinity[water]))
    assert collide(*floor_bits, 1, 1)  # MuJoCo's default bits: any free object a task adds
    assert not collide(*floor_bits, ROBOT_CONTYPE, ROBOT_CONAFFINITY)


def test_the_table_and_the_floor_set_the_landing_contacts_the_container_and_cup_do_not(pour_env):
    model = pour_env.model
    water = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "water_00")
    for name in LANDING_GEOMS:
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert model.geom_priority[geom] > model.geom_priority[water]
        assert model.geom_condim[geom] == 6 and model.geom_friction[geom][2] > 0.0
    for name in ("container_0", "cup_0"):   # inside them the water keeps its frictionless contacts
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert model.geom_priority[geom] < model.geom_priority[water]


# ----------------------------------------------------------------------------- landing
def test_spheres_dropped_on_the_table_come_to_rest_where_they_land(pour_env):
    """24 spheres dropped from 0.15 m with 0.5 m/s horizontal speed: after 1 s each lies on the
    table at rest, within 5 cm of where it first touched it, having bounced back < 2 mm."""
    env = pour_env
    env.reset(seed=0)
    n = env.task.n_spheres
    directions = np.random.default_rng(0).uniform(0.0, 2.0 * np.pi, n)
    velocities = np.column_stack([0.5 * np.cos(directions), 0.5 * np.sin(directions), np.zeros(n)])
    place_spheres(env, dropped_grid(n, 0.15), velocities)
    landed = np.zeros(n, dtype=bool)
    landing_xy = np.zeros((n, 2))
    highest_after_landing = np.full(n, -np.inf)
    for _ in range(1000):   # 1 s
        mujoco.mj_step(env.model, env.data)
        z = env.task._qpos[:, 2]
        touching = z <= ON_TABLE_Z
        landing_xy[touching & ~landed] = env.task._qpos[touching & ~landed, :2]
        landed |= touching
        highest_after_landing[landed] = np.maximum(highest_after_landing[landed], z[landed])
    positions = env.task.sphere_positions(env.physics)
    assert landed.all()
    assert sphere_speeds(env).max() < REST_SPEED
    np.testing.assert_allclose(positions[:, 2], ON_TABLE_Z, atol=1e-3)
    assert np.linalg.norm(positions[:, :2] - landing_xy, axis=1).max() < 0.05
    assert (highest_after_landing - ON_TABLE_Z).max() < 0.002


def test_a_sphere_dropped_on_the_table_hardly_bounces(pour_env):
    """Restitution ~0 for water: upward speed after the impact < 5 % of the impact speed (2 m/s)."""
    env = pour_env
    env.reset(seed=0)
    n = env.task.n_spheres
    place_spheres(env, dropped_grid(n, 0.2), np.zeros((n, 3)))
    impact_speed = rebound_speed = 0.0
    for _ in range(400):
        vz = env.task._qvel[:, 2].copy()
        mujoco.mj_step(env.model, env.data)
        impact_speed = max(impact_speed, float(-vz.min()))
        if env.task._qpos[:, 2].min() <= ON_TABLE_Z:
            rebound_speed = max(rebound_speed, float(env.task._qvel[:, 2].max()))
    assert impact_speed == pytest.approx(2.0, abs=0.1)
    assert rebound_speed < 0.05 * impact_speed


def test_a_sphere_off_the_table_lands_on_the_floor_and_stays(pour_env):
    """Dropped beside the table (0.3 m past its edge), a sphere falls 0.7 m and lies on the floor."""
    env = pour_env
    env.reset(seed=0)
    n = env.task.n_spheres
    positions = dropped_grid(n, 0.15)
    positions[0] = (TABLE_CENTRE[0] + TABLE_HALF[0] + 0.3, 0.0, TABLE_TOP_Z)
    place_spheres(env, positions, np.zeros((n, 3)))
    for _ in range(1500):   # 1.5 s
        mujoco.mj_step(env.model, env.data)
    sphere = env.task.sphere_positions(env.physics)[0]
    np.testing.assert_allclose(sphere, (positions[0][0], 0.0, FLOOR_Z + SPHERE_RADIUS), atol=1e-3)
    assert sphere_speeds(env)[0] < REST_SPEED
    info = env.task.info(env.physics)
    assert info["spilled_on_floor"] == 1 / n and info["spilled_on_table"] == (n - 1) / n
    assert_spill_info_consistent(info, n)


# ----------------------------------------------------------------------------- a missed pour
def test_a_missed_pour_stays_on_the_table_at_rest(pour_env):
    """The nominal pour with the cup out of the way: every sphere ends above the floor, within
    SPILL_BOUND of the table (in fact on it), at rest; ``info`` says so."""
    obs, reward, info = run_episode(pour_env, {"cup_pos": FAR_CUP})
    positions = pour_env.task.sphere_positions(pour_env.physics)
    assert positions[:, 2].min() >= FLOOR_Z - SPHERE_RADIUS
    assert distance_outside_table(positions[:, :2]).max() <= SPILL_BOUND
    assert sphere_speeds(pour_env).max() < REST_SPEED
    assert info["spilled"] == 1.0 and info["spilled_on_table"] == 1.0
    assert_spill_info_consistent(info, pour_env.task.n_spheres)
    spread = np.linalg.norm(positions[:, :2] - np.asarray(FAR_CUP[:2]), axis=1)
    assert info["spill_max_distance"] == pytest.approx(spread.max())
    assert info["spill_mean_distance"] == pytest.approx(spread.mean())
    assert obs["task"][7] == info["poured"] == 0.0            # observation as before
    assert reward == pytest.approx(-1 / 1.2 + 0.1 * info["over_cup"] * (1 + info["tilted"]) / 1.2)


def test_the_nominal_pour_still_fills_the_cup(pour_env):
    obs, reward, info = run_episode(pour_env)
    assert info["poured"] == obs["task"][7] == 1.0 and info["is_success"]
    assert reward >= 1 / 1.2                                   # poured, nothing spilled
    assert all(info[key] == 0.0 for key in SPILL_KEYS)
    np.testing.assert_allclose(info["cup_pos"], DEMONSTRATED_CUP)


# ----------------------------------------------------------------------------- info
def test_info_has_the_same_keys_at_reset_and_after_a_spill(pour_env):
    _, info = pour_env.reset(seed=0)
    assert all(info[key] == 0.0 for key in SPILL_KEYS) and info["remaining"] == 1.0
    assert_spill_info_consistent(info, pour_env.task.n_spheres)
    n = pour_env.task.n_spheres
    place_spheres(pour_env, dropped_grid(n, 0.0), np.zeros((n, 3)))
    # reset's info: the summary and the per-step reward terms (so an autoreset has a step's keys)
    assert set(pour_env.task.info(pour_env.physics)) | {"over_cup", "tilted", "is_success"} == set(info)


def test_spill_places_partition_the_spilled_spheres():
    positions = np.array([
        [0.6, 0.0, ON_TABLE_Z - 0.002],              # on the table (sunk 2 mm)
        [0.6, 0.0, ON_TABLE_Z],                       # the same, but in the cup or container
        [TABLE_CENTRE[0] + TABLE_HALF[0] + 0.01, 0.0, ON_TABLE_Z],   # beside the table: falling
        [1.5, 0.0, FLOOR_Z + SPHERE_RADIUS],          # on the floor
        [0.6, 0.0, ON_TABLE_Z + 0.05],                # in the air over the table
    ])
    spilled = np.array([True, False, True, True, True])
    on_table, on_floor, elsewhere = spill_places(positions, spilled)
    np.testing.assert_array_equal(on_table, [True, False, False, False, False])
    np.testing.assert_array_equal(on_floor, [False, False, False, True, False])
    np.testing.assert_array_equal(elsewhere, [False, False, True, False, True])
    largest, mean = spill_spread(positions, spilled, (0.6, 0.0, TABLE_TOP_Z))
    assert largest == pytest.approx(0.9) and mean == pytest.approx((0.0 + 0.51 + 0.9 + 0.0) / 4)
    assert spill_spread(positions, np.zeros(5, dtype=bool), (0.6, 0.0, TABLE_TOP_Z)) == (0.0, 0.0)


def test_a_vector_env_stacks_the_spill_info():
    vector = gym.vector.SyncVectorEnv([lambda: gym.make("envs:BaxterPour-v0", n_spheres=2)] * 2)
    try:
        _, infos = vector.reset(seed=0)
        for key in ("poured", "spilled", "remaining", *SPILL_KEYS):
            assert infos[key].shape == (2,) and infos[key].dtype == np.float64
        assert infos["cup_pos"].shape == (2, 3)
    finally:
        vector.close()
