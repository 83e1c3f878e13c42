"""Simulated kinesthetic teaching: a compliant "hand" guides the arm along a plan.

On the real robot a person grabs the arm (in gravity compensation, zero motor
torque) and moves it. Here the person's hand is a spring-damper that pulls the
arm towards a time-varying plan, applied as an external force, never through
the motors:

* joint space (``mode="joint"``): tau_hand = K (q_plan(t) - q) - D qd, applied
  as ``qfrc_applied`` on the seven arm joints (the person moves chosen joints,
  e.g. s0, e1, w0, w1 of the pouring demo, and holds the others);
* task space (``mode="cartesian"``): a force K_x (x_plan(t) - x) - D_x xd and a
  torque K_r rot_err - D_r omega at the tool point, applied through
  ``xfrc_applied`` on the hand body (the person holds the wrist and draws).

The hand is compliant, so the recorded motion lags and sags a little (held
objects are not gravity-compensated), like a real demonstration. Joint angles
are recorded at ``record_rate`` (100 Hz, the SDK recorder's default) with
additive encoder noise; the tool point is recorded too (task-space demos).
Person-to-person variability (timing, amplitude, tremor) belongs to the plan,
which each task's demonstrator draws from its seeded RNG.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from .robot import BaxterPhysics


@dataclass(frozen=True)
class Recording:
    """One demonstration as recorded: times (T,) s, joint angles (T, 7) rad, tool positions (T, 3) m."""

    t: np.ndarray
    q: np.ndarray
    tool: np.ndarray


@dataclass(frozen=True)
class HandGains:
    """Stiffness and damping of the guiding hand.

    ``joint_k`` N·m/rad and ``joint_d`` N·m·s/rad per joint (joint mode);
    ``force_k`` N/m, ``force_d`` N·s/m, ``torque_k`` N·m/rad, ``torque_d`` N·m·s/rad (cartesian mode).
    Defaults: a firm but compliant human grip — the recorded motion lags the plan
    by a few mrad / mm (measured: ~0.3 mrad at rest, ~1e-4 m after a 0.1 m pull),
    stiffness scaled down towards the light wrist so the 1 ms step stays stable.
    """

    joint_k: tuple[float, ...] = (300.0, 300.0, 200.0, 200.0, 60.0, 60.0, 30.0)
    joint_d: tuple[float, ...] = (30.0, 30.0, 20.0, 20.0, 4.0, 4.0, 2.0)
    force_k: float = 3000.0
    force_d: float = 120.0
    torque_k: float = 60.0
    torque_d: float = 3.0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~10x more at this size)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def guide(physics: BaxterPhysics, duration: float, *, joint_plan: Callable[[float], np.ndarray] | None = None,
          tool_plan: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None,
          gains: HandGains | None = None, record_rate: float = 100.0, encoder_noise: float = 2e-4,
          rng: np.random.Generator | None = None,
          on_step: Callable[[BaxterPhysics, float], None] | None = None) -> Recording:
    """Guide the arm for ``duration`` s and record it.

    Exactly one of ``joint_plan(t) -> q (7,)`` (rad) or ``tool_plan(t) -> (position (3,) m,
    rotation (3, 3))`` gives the hand's target at time t. The motors send zero torque
    (the robot is in gravity compensation). ``on_step(physics, t)`` is called after every
    physics step (e.g. to record ink). The caller sets the initial state.
    """
    if (joint_plan is None) == (tool_plan is None):
        raise ValueError("give exactly one of joint_plan or tool_plan")
    gains = gains or HandGains()
    rng = rng or np.random.default_rng(0)
    model, data, handles = physics.model, physics.data, physics.handles
    dt = float(model.opt.timestep)
    n_steps = int(round(duration / dt))
    every = max(int(round(1.0 / (record_rate * dt))), 1)
    jk, jd = np.asarray(gains.joint_k), np.asarray(gains.joint_d)
    body = handles.hand_body_id
    site = handles.tool_site_id
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    times, angles, tools = [], [], []
    data.ctrl[handles.actuator_ids] = 0.0
    for step in range(n_steps + 1):
        t = step * dt
        if step % every == 0:
            times.append(t)
            angles.append(data.qpos[handles.qpos_adr] + encoder_noise * rng.standard_normal(7))
            tools.append(data.site_xpos[site].copy())
        if step == n_steps:
            break
        data.qfrc_applied[:] = 0.0
        data.xfrc_applied[:] = 0.0
        if joint_plan is not None:
            q = data.qpos[handles.qpos_adr]
            qd = data.qvel[handles.dof_adr]
            data.qfrc_applied[handles.dof_adr] = jk * (joint_plan(t) - q) - jd * qd
        else:
            target, rotation = tool_plan(t)
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            velocity = jacp @ data.qvel
            omega = jacr @ data.qvel
            current = data.site_xmat[site].reshape(3, 3)
            error = 0.5 * (_cross(current[:, 0], rotation[:, 0]) + _cross(current[:, 1], rotation[:, 1])
                           + _cross(current[:, 2], rotation[:, 2]))
            force = gains.force_k * (target - data.site_xpos[site]) - gains.force_d * velocity
            torque = gains.torque_k * error - gains.torque_d * omega
            # a wrench at the tool point, expressed at the hand body's CoM for xfrc_applied
            lever = data.site_xpos[site] - data.xipos[body]
            data.xfrc_applied[body, :3] = force
            data.xfrc_applied[body, 3:] = torque + _cross(lever, force)
        mujoco.mj_step(model, data)
        if on_step is not None:
            on_step(physics, t + dt)
    data.qfrc_applied[:] = 0.0
    data.xfrc_applied[:] = 0.0
    return Recording(np.asarray(times), np.asarray(angles), np.asarray(tools))
