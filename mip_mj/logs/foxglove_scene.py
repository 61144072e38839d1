"""The robot as a ``foxglove.SceneUpdate`` (the ``/mip/scene`` channel): one entity per body
(world floor, chassis, each wheel) holding its visual geoms as cubes and cylinders, in the
frames ``/tf`` moves (``world``, ``chassis``, ``right_wheel``, ``left_wheel``), so Foxglove's
3D panel draws the robot driving and tilting. Sizes in m, poses relative to the body frame.

:data:`LAYOUT` is the Foxglove layout shipped with the package (a 3D panel following the chassis,
plots of x, φ, the wheel torques and the sliding variable):
``python -c "from mip_mj.logs.foxglove_scene import LAYOUT; print(LAYOUT)"`` prints its path.
"""

from __future__ import annotations

from importlib.resources import files

import mujoco
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)

from mip_mj.robot.state import WHEELS

#: The Foxglove layout (import it in Foxglove: Layouts → Import from file).
LAYOUT = files("mip_mj.logs") / "foxglove_layout.json"
COLLISION_GROUP = 3  # collision-only geoms (the narrow tyres) are not drawn
FLOOR_HALF = 2.0  # m, the drawn extent of the (infinite) floor plane
#: (frame id = /tf child frame, MuJoCo body name); the floor lives in the fixed frame.
BODY_FRAMES = (("world", "world"), ("chassis", "chassis"), *((w, w) for w in WHEELS))


def timestamp(ns: int) -> Timestamp:
    """A Foxglove Timestamp from integer nanoseconds."""
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _pose(model: mujoco.MjModel, g: int) -> Pose:
    p, q = model.geom_pos[g], model.geom_quat[g]  # MuJoCo quaternion: w, x, y, z
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0])))


def _color(model: mujoco.MjModel, g: int) -> Color:
    r, gr, b, a = (float(v) for v in model.geom_rgba[g])
    return Color(r=r, g=gr, b=b, a=a)


def body_primitives(model: mujoco.MjModel, body: int) -> tuple[list[CubePrimitive], list[CylinderPrimitive]]:
    """The visual geoms of one body as Foxglove primitives (boxes, cylinders; a plane as a
    thin square). MuJoCo sizes are half-sizes; a cylinder's axis is its z in both."""
    cubes, cylinders = [], []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body or model.geom_group[g] == COLLISION_GROUP:
            continue
        s, kind = model.geom_size[g], model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            cubes.append(CubePrimitive(pose=_pose(model, g), size=Vector3(x=2 * s[0], y=2 * s[1], z=2 * s[2]),
                                       color=_color(model, g)))
        elif kind == mujoco.mjtGeom.mjGEOM_PLANE:
            cubes.append(CubePrimitive(pose=_pose(model, g), size=Vector3(x=2 * FLOOR_HALF, y=2 * FLOOR_HALF, z=0.001),
                                       color=Color(r=0.35, g=0.45, b=0.55, a=1.0)))
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            d = 2 * float(s[0])
            cylinders.append(CylinderPrimitive(pose=_pose(model, g), size=Vector3(x=d, y=d, z=2 * float(s[1])),
                                               bottom_scale=1.0, top_scale=1.0, color=_color(model, g)))
    return cubes, cylinders


def shapes(model: mujoco.MjModel) -> dict[str, tuple[list[CubePrimitive], list[CylinderPrimitive]]]:
    """Each drawn body's primitives (frame id → cubes, cylinders)."""
    return {frame: body_primitives(model, model.body(body).id) for frame, body in BODY_FRAMES}


def scene_update(model: mujoco.MjModel, ns: int, drawn: dict | None = None) -> SceneUpdate:
    """Every body's entity at log time ``ns``; frame-locked, so it follows ``/tf``
    (``drawn``: :func:`shapes` of ``model``, when already computed)."""
    entities = []
    drawn = shapes(model) if drawn is None else drawn
    for frame, body in BODY_FRAMES:
        cubes, cylinders = drawn[frame]
        if cubes or cylinders:
            entities.append(SceneEntity(timestamp=timestamp(ns), frame_id=frame, id=body, frame_locked=True,
                                        lifetime=Duration(sec=0, nsec=0), cubes=cubes, cylinders=cylinders))
    return SceneUpdate(entities=entities)

