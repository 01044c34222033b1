"""The Foxglove scene of an MCAP log: frame names, message pieces (time stamps, vectors,
poses, colours) and the SceneUpdate primitives (cubes, spheres, cylinders, line strips) that
draw the model's geoms in Foxglove's 3D panel. Positions in MuJoCo's z-up world."""

from __future__ import annotations

import numpy as np

from heli_mj.sim import frames

WORLD, HELI, DECK = "world", "helicopter", "deck"


def stamp(t_ns: int) -> dict:
    """A Foxglove time from nanoseconds."""
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def vec(v) -> dict:
    """A foxglove.Vector3 / Point3 (x, y, z)."""
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def ned(v) -> dict:
    """A NED vector of heli_mj's own topics (n, e, d)."""
    return {"n": float(v[0]), "e": float(v[1]), "d": float(v[2])}


def _color(rgba) -> dict:
    return {"r": float(rgba[0]), "g": float(rgba[1]), "b": float(rgba[2]), "a": float(rgba[3])}


def _pose(pos, quat_wxyz) -> dict:
    return {"position": vec(pos), "orientation": frames.quat_wxyz_to_xyzw(quat_wxyz)}


def entity(t_ns: int, frame_id: str, eid: str, frame_locked: bool, **prims) -> dict:
    """A foxglove.SceneEntity holding the given primitive lists (the others empty)."""
    e = {
        "timestamp": stamp(t_ns), "frame_id": frame_id, "id": eid,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": frame_locked, "metadata": [],
    }
    for k in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        e[k] = prims.get(k, [])
    return e


def line_strip(points_mj: np.ndarray, rgba, thickness: float) -> dict:
    """A foxglove.LinePrimitive strip through world points, `thickness` in pixels."""
    return {
        "type": 0, "pose": _pose((0, 0, 0), (1, 0, 0, 0)), "thickness": thickness,
        "scale_invariant": True, "points": [vec(p) for p in points_mj],
        "color": _color(rgba), "colors": [], "indices": [],
    }


def _geom_rgba(model, g: int) -> np.ndarray:
    """The colour a geom is drawn in: its material's, tinted by a texture's mean colour."""
    rgba = np.array(model.geom_rgba[g], dtype=float)
    mat = int(model.geom_matid[g])
    if mat >= 0:
        rgba = np.array(model.mat_rgba[mat], dtype=float)
        tex = int(model.mat_texid[mat][1]) if model.mat_texid.ndim == 2 else int(
            model.mat_texid[mat])
        if tex >= 0:  # a textured material: use the texture's mean colour
            adr, n = int(model.tex_adr[tex]), int(model.tex_nchannel[tex])
            size = int(model.tex_width[tex] * model.tex_height[tex] * n)
            px = np.asarray(model.tex_data[adr:adr + size], dtype=float).reshape(-1, n)
            rgba[:3] *= px[:, :3].mean(axis=0) / 255.0
    return rgba


def body_primitives(model, body: int) -> dict[str, list]:
    """Foxglove primitives for the visible geoms of one body and the bodies it carries (the
    compliant gear's skids, drawn where they are at rest), in the body's frame."""
    import mujoco

    G = mujoco.mjtGeom
    out: dict[str, list] = {"cubes": [], "spheres": [], "cylinders": []}
    for g in range(model.ngeom):
        if model.body_rootid[model.geom_bodyid[g]] != body:
            continue
        rgba = _geom_rgba(model, g)
        if rgba[3] <= 0.0:
            continue
        typ, size = int(model.geom_type[g]), model.geom_size[g]
        pose = _pose(model.geom_pos[g], model.geom_quat[g])
        col = _color(rgba)
        if typ == G.mjGEOM_BOX:
            out["cubes"].append({"pose": pose, "size": vec(2 * size), "color": col})
        elif typ == G.mjGEOM_PLANE:
            sx = 2 * size[0] if size[0] > 0 else 200.0
            sy = 2 * size[1] if size[1] > 0 else 200.0
            out["cubes"].append({"pose": pose, "size": vec((sx, sy, 0.01)), "color": col})
        elif typ == G.mjGEOM_SPHERE:
            out["spheres"].append({"pose": pose, "size": vec([2 * size[0]] * 3), "color": col})
        elif typ == G.mjGEOM_ELLIPSOID:
            out["spheres"].append({"pose": pose, "size": vec(2 * size), "color": col})
        elif typ in (G.mjGEOM_CYLINDER, G.mjGEOM_CAPSULE):
            length = 2 * size[1] + (2 * size[0] if typ == G.mjGEOM_CAPSULE else 0.0)
            out["cylinders"].append({
                "pose": pose, "size": vec((2 * size[0], 2 * size[0], length)),
                "bottom_scale": 1.0, "top_scale": 1.0, "color": col,
            })
    return out


def arrow(start_mj, end_mj, rgba, diameter: float = 0.04) -> dict:
    """A foxglove.ArrowPrimitive from `start_mj` to `end_mj` (world points; Foxglove's arrow
    points along its pose's +x, so the pose turns +x onto the arrow)."""
    a, b = np.asarray(start_mj, dtype=float), np.asarray(end_mj, dtype=float)
    d = b - a
    length = float(np.linalg.norm(d))
    u = d / length if length > 0 else np.array([1.0, 0.0, 0.0])
    # the shortest rotation taking (1, 0, 0) onto u: q = (1 + u_x, 0, -u_z, u_y) normalised
    w, qv = 1.0 + u[0], np.array([0.0, -u[2], u[1]])
    if w < 1e-9:  # u = -x: half a turn about z
        w, qv = 0.0, np.array([0.0, 0.0, 1.0])
    n = float(np.sqrt(w * w + qv @ qv))
    head = min(0.3 * length, 0.15)
    return {
        "pose": {"position": vec(a), "orientation": {"x": qv[0] / n, "y": qv[1] / n,
                                                     "z": qv[2] / n, "w": w / n}},
        "shaft_length": max(length - head, 0.0), "shaft_diameter": diameter,
        "head_length": head, "head_diameter": 2.5 * diameter, "color": _color(rgba),
    }
