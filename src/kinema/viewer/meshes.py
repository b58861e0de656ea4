"""Unit shapes the renderer instances per bone: positions and normals as ``(V, 6)`` float32."""

from __future__ import annotations

import numpy as np


def box_mesh() -> np.ndarray:
    """A box ``x, z`` in [-1, 1], ``y`` in [0, 1] (a bone from its base along +y), as triangles."""
    corner = (np.array([-1.0, 0.0, -1.0]), np.array([1.0, 1.0, 1.0]))
    tris = []
    for axis in range(3):
        for side in (0, 1):
            normal = np.zeros(3)
            normal[axis] = 1.0 if side else -1.0
            u, v = (i for i in range(3) if i != axis)
            quad = []
            for cu, cv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.empty(3)
                p[axis], p[u], p[v] = corner[side][axis], corner[cu][u], corner[cv][v]
                quad.append(p)
            tris += [np.r_[quad[i], normal] for i in (0, 1, 2, 0, 2, 3)]
    return np.array(tris, np.float32)


def cylinder_strip(segments: int = 12) -> np.ndarray:
    """An open cylinder of radius 1 around +y, ``y`` in [0, 1], as one triangle strip (few vertices to shade)."""
    ang = np.linspace(0, 2 * np.pi, segments + 1)
    ring = np.stack([np.cos(ang), np.zeros_like(ang), np.sin(ang)], -1)
    verts = []
    for p in ring:
        verts += [np.r_[p, p], np.r_[p + [0, 1, 0], p]]
    return np.array(verts, np.float32)


# A camera-facing square the sphere impostors are ray-traced in: two triangles, corners in [-1, 1].
IMPOSTOR_QUAD = np.array([[-1, -1], [1, -1], [-1, 1], [-1, 1], [1, -1], [1, 1]], np.float32)


GRID_COLOUR = (0.34, 0.35, 0.38)
GROUND_Y = -1e-3  # the checker ground, just under the grid's lines at y = 0
AXIS_COLOUR = (0.55, 0.55, 0.58)  # the lines through the origin (x = 0, z = 0)


def ground_grid(centre: tuple[float, float], radius: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The ground around ``centre`` (x, z): grid lines ``(L, 6)`` (position, colour) and a disc ``(V, 3)``.

    Lines fall on whole multiples of ``step`` in world coordinates (the centre snaps to
    one), so the grid stays put as the ground moves along with the camera. The disc is a
    fan of triangles around a circle just under ``y = 0``: the ground fades out at its
    rim anyway, so its corners would only cost shading.
    """
    cx, cz = (round(float(c) / step) * step for c in centre)
    n = int(np.ceil(radius / step))
    e = n * step
    ticks = np.arange(-n, n + 1) * step
    xs, zs = cx + ticks, cz + ticks
    lines = np.empty((2 * len(ticks), 2, 6), np.float32)
    lines[: len(ticks), :, 0] = xs[:, None]  # along z at each x
    lines[: len(ticks), :, 2] = [cz - e, cz + e]
    lines[len(ticks) :, :, 0] = [cx - e, cx + e]  # along x at each z
    lines[len(ticks) :, :, 2] = zs[:, None]
    lines[:, :, 1] = 0.0
    on_axis = np.abs(np.concatenate([xs, zs])) < 1e-9
    lines[:, :, 3:] = np.where(on_axis[:, None, None], AXIS_COLOUR, GRID_COLOUR)
    ang = np.linspace(0, 2 * np.pi, 49)
    ring = np.stack([np.cos(ang), np.zeros_like(ang), np.sin(ang)], -1) * (e / np.cos(np.pi / 48))
    fan = np.stack([np.zeros((48, 3)), ring[:-1], ring[1:]], 1).reshape(-1, 3) + [cx, GROUND_Y, cz]
    return lines.reshape(-1, 6), fan.astype(np.float32)
