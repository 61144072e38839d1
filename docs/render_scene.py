"""Draw the robot from an MCAP log's /mip/scene entities placed by its /tf frames (what
Foxglove's 3D panel composes), at given times, with matplotlib; print both for one time.

    python docs/render_scene.py logs/disturbance_*.mcap --times 0 4.8 5.8 --out scene.png
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.spatial.transform import Rotation

from mip_mj.logs import mcap as mcap_log
from mip_mj.plotting import pyplot, save


def frame_at(log, child: str, t: float) -> tuple[np.ndarray, Rotation]:
    tf = log.tf[child]
    k = max(0, int(np.searchsorted(tf["t"], t + 1e-9, side="right")) - 1)  # the latest pose at or before t
    return tf["translation"][k], Rotation.from_quat(tf["quaternion"][k])


def world_pose(log, frame: str, t: float) -> tuple[np.ndarray, Rotation]:
    """world ← frame, composing /tf (chassis under world, wheels under chassis)."""
    if frame == "world":
        return np.zeros(3), Rotation.identity()
    p, r = frame_at(log, frame, t)
    if frame == "chassis":
        return p, r
    pc, rc = frame_at(log, "chassis", t)
    return pc + rc.apply(p), rc * r


def faces(kind: str, size: np.ndarray) -> list[np.ndarray]:
    """Polygons of a cube (size = full extents) or a z-axis cylinder (size = bounding box)."""
    if kind == "cube":
        c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size / 2
        idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
        return [c[list(i)] for i in idx]
    a = np.linspace(0, 2 * np.pi, 25)
    ring = np.column_stack([np.cos(a) * size[0] / 2, np.sin(a) * size[1] / 2, np.zeros_like(a)])
    lift = np.array([0.0, 0.0, size[2] / 2])
    top, bot = ring + lift, ring - lift
    return [top, bot] + [np.array([bot[i], bot[i + 1], top[i + 1], top[i]]) for i in range(24)]


def primitives(log, t: float):
    """(kind, colour, world polygons) of every primitive in the latest SceneUpdate at or before t."""
    scene = [m for ts, m in log.scene if ts <= t + 1e-9][-1]
    for e in scene.entities:
        p0, r0 = world_pose(log, e.frame_id, t)
        for kind, prims in (("cube", e.cubes), ("cylinder", e.cylinders)):
            for c in prims:
                q = c.pose.orientation
                r = r0 * Rotation.from_quat([q.x, q.y, q.z, q.w])
                p = p0 + r0.apply([c.pose.position.x, c.pose.position.y, c.pose.position.z])
                polys = [p + r.apply(f) for f in faces(kind, np.array([c.size.x, c.size.y, c.size.z]))]
                yield e.id, kind, (c.color.r, c.color.g, c.color.b, c.color.a), polys


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("mcap")
    ap.add_argument("--times", type=float, nargs="+", default=[0.0, 4.8, 5.8])
    ap.add_argument("--out", default="scene.png")
    args = ap.parse_args()
    log = mcap_log.read(args.mcap)
    t = args.times[len(args.times) // 2]
    scene_t, scene = [(ts, m) for ts, m in log.scene if ts <= t + 1e-9][-1]
    print(f"/mip/scene message at t = {scene_t:.3f} s (latest at or before t = {t:.3f} s):")
    for e in scene.entities:
        shapes = [f"cube {c.size.x:.3f}×{c.size.y:.3f}×{c.size.z:.3f} m at z={c.pose.position.z:.3f}" for c in e.cubes]
        shapes += [f"cylinder ⌀{c.size.x:.3f} m × {c.size.z:.4f} m" for c in e.cylinders]
        print(f"  entity {e.id!r:14} frame_id {e.frame_id!r:14} frame_locked={e.frame_locked}: {'; '.join(shapes)}")
    print(f"/tf at t = {t:.3f} s:")
    for child in log.tf:
        p, r = frame_at(log, child, t)
        parent = "world" if child == "chassis" else "chassis"
        print(f"  {parent} → {child:12} translation [{p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f}] m, "
              f"rotation about y {np.degrees(r.as_rotvec()[1]):+.2f}°")
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = pyplot().figure(figsize=(4 * len(args.times), 4.5))
    for i, ti in enumerate(args.times):
        ax = fig.add_subplot(1, len(args.times), i + 1, projection="3d")
        x0 = frame_at(log, "chassis", ti)[0]
        for eid, _kind, colour, polys in primitives(log, ti):
            if eid == "world":  # the 4 m floor: matplotlib's painter's sort would draw it over the robot
                continue
            ax.add_collection3d(Poly3DCollection(polys, facecolor=colour, edgecolor=(0, 0, 0, 0.15), lw=0.2))
        ax.set(xlim=(x0[0] - 0.4, x0[0] + 0.4), ylim=(-0.4, 0.4), zlim=(0, 0.8), xlabel="x [m]", ylabel="y [m]",
               zlabel="z [m]", box_aspect=(1, 1, 1))
        ax.view_init(elev=15, azim=-55)
        phi = np.degrees(log.topics["/mip/state"]["phi"][np.searchsorted(log.topics["/mip/state"]["t"], ti)])
        ax.set_title(f"t = {ti:.1f} s, φ = {phi:+.1f}°", fontsize=9)
    save(fig, args.out, "robot drawn from /mip/scene placed by /tf")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
