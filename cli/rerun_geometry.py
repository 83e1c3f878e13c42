"""MuJoCo scene geometry as rerun archetypes: which geoms are drawn, their shapes and colours.

Used by :meth:`cli.recording.RunRecording.log_scene`, which logs each body's geoms once
(static, in the body frame) and the bodies' poses over time.

* Drawn geoms (:func:`visible_geoms_by_body`): MuJoCo visual groups 0-2 (the viewer's
  default) with non-zero alpha.
* Shapes (:func:`geom_archetypes`), by entity name: ``boxes`` (:class:`rerun.Boxes3D`: boxes,
  planes as flat boxes of half-thickness 0.5 mm (an infinite plane 2 m from its centre), and
  meshes, height fields and SDFs as their bounding boxes), ``ellipsoids``
  (:class:`rerun.Ellipsoids3D`: ellipsoids and spheres), ``capsules``
  (:class:`rerun.Capsules3D`) and ``cylinders`` (:class:`rerun.Cylinders3D`); sizes in m.
* Colours (:func:`geom_colors`): ``geom_rgba``, or the material's colour where the geom keeps
  MuJoCo's default grey, as RGBA uint8.
* Quaternions: MuJoCo stores w x y z, rerun takes x y z w (:func:`xyzw`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr

if TYPE_CHECKING:
    import mujoco

__all__ = ["geom_archetypes", "geom_colors", "object_name", "rest_poses", "rgba_u8", "rotate",
           "visible_geoms_by_body", "xyzw"]

#: Geoms of these MuJoCo visual groups are drawn (the viewer's default).
VISIBLE_GROUPS = (0, 1, 2)
#: Half-size (m) of an infinite plane (MuJoCo size 0), and the half-thickness (m) of a plane's box.
PLANE_HALF_SIZE = 2.0
PLANE_HALF_THICKNESS = 5e-4


def rgba_u8(rgba: np.ndarray) -> np.ndarray:
    """RGBA floats in [0, 1] (n, 4) as uint8."""
    return np.clip(np.round(np.asarray(rgba) * 255.0), 0, 255).astype(np.uint8)


def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (..., 4, w x y z) in rerun's order (x y z w)."""
    return np.asarray(quat_wxyz)[..., [1, 2, 3, 0]]


def rotate(quat_wxyz: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate vectors (n, 3) by unit quaternions (n, 4, w x y z)."""
    w = quat_wxyz[:, :1]
    axis = quat_wxyz[:, 1:]
    t = 2.0 * np.cross(axis, vectors)
    return vectors + w * t + np.cross(axis, t)


def geom_colors(model: mujoco.MjModel, geoms: np.ndarray) -> np.ndarray:
    """Colours (n, 4) uint8 of geoms: ``geom_rgba``, or the material's where the geom keeps the
    default grey (0.5, 0.5, 0.5, 1)."""
    rgba = np.array(model.geom_rgba[geoms], dtype=float)
    matid = model.geom_matid[geoms]
    default = np.all(np.isclose(rgba, [0.5, 0.5, 0.5, 1.0]), axis=1)
    use_material = (matid >= 0) & default
    if np.any(use_material):
        rgba[use_material] = model.mat_rgba[matid[use_material]]
    return rgba_u8(rgba)


def geom_archetypes(model: mujoco.MjModel, geoms: np.ndarray) -> dict[str, Any]:
    """Rerun archetypes of the geoms ``geoms`` (indices, all of one body) in the body frame, by
    entity name: ``boxes`` (boxes, planes as flat boxes, meshes/height fields/SDFs as their
    bounding boxes), ``ellipsoids`` (ellipsoids, spheres), ``capsules``, ``cylinders``."""
    import mujoco

    g = mujoco.mjtGeom
    types = model.geom_type[geoms]
    size = np.array(model.geom_size[geoms], dtype=float)
    pos = np.array(model.geom_pos[geoms], dtype=float)
    quat = np.array(model.geom_quat[geoms], dtype=float)
    colors = geom_colors(model, geoms)
    out: dict[str, Any] = {}

    box = types == int(g.mjGEOM_BOX)
    plane = types == int(g.mjGEOM_PLANE)
    other = np.isin(types, [int(g.mjGEOM_MESH), int(g.mjGEOM_HFIELD), int(g.mjGEOM_SDF)])
    half = np.where(box[:, None], size, 0.0)
    centre = pos.copy()
    if np.any(plane):
        extent = np.where(size[:, :2] > 0, size[:, :2], PLANE_HALF_SIZE)
        half[plane] = np.column_stack([extent[plane], np.full(int(plane.sum()), PLANE_HALF_THICKNESS)])
        centre[plane] -= rotate(quat[plane], np.tile([0.0, 0.0, PLANE_HALF_THICKNESS], (int(plane.sum()), 1)))
    if np.any(other):
        aabb = np.array(model.geom_aabb[geoms][other], dtype=float)
        half[other] = aabb[:, 3:]
        centre[other] += rotate(quat[other], aabb[:, :3])
    boxes = box | plane | other
    if np.any(boxes):
        out["boxes"] = rr.Boxes3D(half_sizes=half[boxes], centers=centre[boxes], quaternions=xyzw(quat[boxes]),
                                  colors=colors[boxes], fill_mode="solid")

    sphere = types == int(g.mjGEOM_SPHERE)
    ellipsoid = types == int(g.mjGEOM_ELLIPSOID)
    round_ = sphere | ellipsoid
    if np.any(round_):
        radii = np.where(sphere[:, None], size[:, :1], size)
        out["ellipsoids"] = rr.Ellipsoids3D(half_sizes=radii[round_], centers=pos[round_],
                                            quaternions=xyzw(quat[round_]), colors=colors[round_],
                                            fill_mode="solid")

    capsule = types == int(g.mjGEOM_CAPSULE)
    if np.any(capsule):
        axis = np.column_stack([np.zeros((int(capsule.sum()), 2)), size[capsule, 1]])
        out["capsules"] = rr.Capsules3D(lengths=2.0 * size[capsule, 1], radii=size[capsule, 0],
                                        translations=pos[capsule] - rotate(quat[capsule], axis),
                                        quaternions=xyzw(quat[capsule]), colors=colors[capsule],
                                        fill_mode="solid")

    cylinder = types == int(g.mjGEOM_CYLINDER)
    if np.any(cylinder):
        out["cylinders"] = rr.Cylinders3D(lengths=2.0 * size[cylinder, 1], radii=size[cylinder, 0],
                                          centers=pos[cylinder], quaternions=xyzw(quat[cylinder]),
                                          colors=colors[cylinder], fill_mode="solid")
    return out


def visible_geoms_by_body(model: mujoco.MjModel) -> dict[int, np.ndarray]:
    """Indices of the drawn geoms (visual groups 0-2, alpha > 0) of each body that has any."""
    visible = (model.geom_rgba[:, 3] > 0) & np.isin(model.geom_group, VISIBLE_GROUPS)
    bodies = model.geom_bodyid
    return {int(b): np.flatnonzero(visible & (bodies == b)) for b in np.unique(bodies[visible])}


def object_name(model: mujoco.MjModel, kind: Any, index: int, prefix: str) -> str:
    """The name of MuJoCo object ``index`` of type ``kind`` (an ``mjtObj``), or ``<prefix><index>``
    if it has none."""
    import mujoco

    return mujoco.mj_id2name(model, kind, index) or f"{prefix}{index}"


def rest_poses(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Body positions (nbody, 3) and orientations (nbody, 4, w x y z) at ``qpos0``."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data.xpos.copy(), data.xquat.copy()
