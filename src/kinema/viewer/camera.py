"""An orbit camera: a target point, an eye on a sphere around it, and a projection.

World space is Y-up. The eye sits at ``target + distance * (cos(el) sin(az), sin(el),
cos(el) cos(az))``, so orbiting changes azimuth and elevation only (the camera never
rolls about its view axis). Matrices are NumPy ``(4, 4)`` acting on column vectors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MAX_ELEVATION = math.radians(89.0)

# name -> (azimuth, elevation) in degrees
VIEWS = {"front": (0.0, 0.0), "side": (90.0, 0.0), "back": (180.0, 0.0), "top": (0.0, 89.0)}


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """The view matrix of a camera at ``eye`` looking at ``target`` (right-handed, -Z forward)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    up = np.array([0.0, 1.0, 0.0]) if up is None else np.asarray(up, float)
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection; ``fov_y`` in radians."""
    f = 1.0 / math.tan(fov_y / 2)
    proj = np.zeros((4, 4))
    proj[0, 0], proj[1, 1] = f / aspect, f
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def orthographic(half_height: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL orthographic projection of a box ``half_height`` tall either side of the axis."""
    proj = np.eye(4)
    proj[0, 0], proj[1, 1] = 1.0 / (half_height * aspect), 1.0 / half_height
    proj[2, 2] = -2.0 / (far - near)
    proj[2, 3] = -(far + near) / (far - near)
    return proj


@dataclass
class Camera:
    """Orbit, pan and zoom around a target; perspective or orthographic."""

    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    azimuth: float = math.radians(30.0)
    elevation: float = math.radians(15.0)
    distance: float = 5.0
    fov_y: float = math.radians(45.0)
    ortho: bool = False

    def __post_init__(self) -> None:
        self.target = np.asarray(self.target, dtype=np.float64).copy()
        self.elevation = float(np.clip(self.elevation, -MAX_ELEVATION, MAX_ELEVATION))
        self._home = (self.target.copy(), self.azimuth, self.elevation, self.distance, self.ortho)

    # -- the frame ------------------------------------------------------------
    @property
    def offset(self) -> np.ndarray:
        """Unit vector from the target to the eye."""
        ce = math.cos(self.elevation)
        return np.array([ce * math.sin(self.azimuth), math.sin(self.elevation), ce * math.cos(self.azimuth)])

    @property
    def eye(self) -> np.ndarray:
        return self.target + self.distance * self.offset

    @property
    def right(self) -> np.ndarray:
        """The camera's left-to-right axis in world space (always horizontal)."""
        return np.array([math.cos(self.azimuth), 0.0, -math.sin(self.azimuth)])

    @property
    def up(self) -> np.ndarray:
        """The camera's bottom-to-top axis in world space."""
        return np.cross(self.offset, self.right)

    # -- the course's mouse actions -------------------------------------------
    def orbit(self, d_azimuth: float, d_elevation: float) -> None:
        """Turn the eye around the target (radians); elevation stops short of the poles."""
        self.azimuth = (self.azimuth + d_azimuth) % (2 * math.pi)
        self.elevation = float(np.clip(self.elevation + d_elevation, -MAX_ELEVATION, MAX_ELEVATION))

    def pan(self, dx: float, dy: float) -> None:
        """Move target and eye together by ``dx`` along the camera's right axis and ``dy`` along its up axis."""
        self.target = self.target + dx * self.right + dy * self.up

    def zoom(self, factor: float) -> None:
        """Move the eye toward (``factor < 1``) or away from the target: ``distance *= factor``."""
        self.distance = float(np.clip(self.distance * factor, 1e-3, 1e5))

    def toggle_projection(self) -> None:
        """Switch between perspective and orthographic."""
        self.ortho = not self.ortho

    def half_height(self) -> float:
        """Half the height of the view at the target's depth (the orthographic extent)."""
        return self.distance * math.tan(self.fov_y / 2)

    # -- mouse deltas in pixels -------------------------------------------------
    def drag_orbit(self, dx_px: float, dy_px: float, height_px: int) -> None:
        """Left-drag: a drag across the window's height turns by 180 degrees."""
        k = math.pi / max(height_px, 1)
        self.orbit(-dx_px * k, dy_px * k)

    def drag_pan(self, dx_px: float, dy_px: float, height_px: int) -> None:
        """Right-drag: the point under the cursor at the target's depth follows the cursor."""
        k = 2 * self.half_height() / max(height_px, 1)
        self.pan(-dx_px * k, dy_px * k)

    def scroll(self, steps: float) -> None:
        """Wheel: each step up moves the eye 10% closer."""
        self.zoom(0.9**steps)

    # -- presets ------------------------------------------------------------------
    def view(self, name: str) -> None:
        """Look from the front, side, back or top (keeps target and distance)."""
        az, el = VIEWS[name]
        self.azimuth, self.elevation = math.radians(az), float(np.clip(math.radians(el), -MAX_ELEVATION, MAX_ELEVATION))

    def frame(self, lo: np.ndarray, hi: np.ndarray, margin: float = 1.15) -> None:
        """Aim at the centre of a bounding box and back off until it all fits."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        self.target = (lo + hi) / 2
        radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
        self.distance = margin * radius / math.sin(self.fov_y / 2)

    def fit(
        self,
        points: np.ndarray,
        aspect: float,
        margin: float = 1.1,
        *,
        radius: np.ndarray | float = 0.0,
        keep_target: bool = False,
    ) -> None:
        """Come as close as ``points`` ``(..., 3)`` allow, from the current direction, every one in view.

        Each point is a sphere of ``radius`` (one, or one per point: what is drawn around a
        joint), and all of it is inside the view, pulled in by ``margin`` (1.1: a tenth of
        the half-view to spare). The target moves to the middle of the points as the camera
        sees them (across and up the view; in depth, halfway through them) unless
        ``keep_target``; the distance is then the smallest that fits. Exact, not iterated:
        a sphere is in view when it is inside the view's four side planes, which bounds the
        eye's place along each axis of the view separately (:func:`_fit_axis`).
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            return
        r = np.broadcast_to(np.asarray(radius, dtype=np.float64), np.shape(points)[:-1]).reshape(-1)
        right, up, back = self.right, self.up, self.offset
        x, y, z = pts @ right, pts @ up, pts @ back
        tan_v = math.tan(self.fov_y / 2)
        tan_h = tan_v * aspect
        here = (float(self.target @ right), float(self.target @ up)) if keep_target else None
        a, e_h = _fit_axis(x, z, r, tan_h / margin, None if here is None else here[0], self.ortho)
        b, e_v = _fit_axis(y, z, r, tan_v / margin, None if here is None else here[1], self.ortho)
        depth = float(self.target @ back) if keep_target else float(z.max() + z.min()) / 2
        self.target = a * right + b * up + depth * back
        # perspective: e_h, e_v are places of the eye along back; orthographic: distances (the
        # view's half-height is distance * tan_v)
        self.distance = max(max(e_h, e_v) - (0.0 if self.ortho else depth), 1e-3)

    def fit_moving(
        self,
        points: np.ndarray,
        anchors: np.ndarray,
        aspect: float,
        margin: float = 1.1,
        *,
        radius: np.ndarray | float = 0.0,
        on_anchor: bool = False,
    ) -> None:
        """:meth:`fit` for a camera that moves with ``anchors`` ``(K, 3)``: ``points`` ``(K, M, 3)`` at K moments.

        The points are fitted as the moving camera sees them (each moment less its anchor)
        and the target is placed for the first moment; moving the target by how far the
        anchor moves then keeps every moment in view. ``on_anchor``: the target is the
        anchor itself (a followed joint), only the distance is fitted.
        """
        pts = np.asarray(points, dtype=np.float64)
        anchors = np.asarray(anchors, dtype=np.float64).reshape(-1, 1, 3)
        if on_anchor:
            self.target = np.zeros(3)
        r = np.broadcast_to(np.asarray(radius, dtype=np.float64), pts.shape[:-1])
        self.fit(pts - anchors, aspect, margin, radius=r, keep_target=on_anchor)
        self.target = self.target + anchors[0, 0]

    def set_home(self) -> None:
        """Make the current camera the one ``reset`` returns to."""
        self._home = (self.target.copy(), self.azimuth, self.elevation, self.distance, self.ortho)

    def reset(self) -> None:
        target, self.azimuth, self.elevation, self.distance, self.ortho = self._home
        self.target = target.copy()

    # -- matrices -------------------------------------------------------------------
    def clip_planes(self) -> tuple[float, float]:
        return self.distance / 100.0, self.distance * 100.0

    def view_matrix(self) -> np.ndarray:
        return look_at(self.eye, self.target, self.up)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        near, far = self.clip_planes()
        if self.ortho:
            return orthographic(self.half_height(), aspect, -far, far)
        return perspective(self.fov_y, aspect, near, far)

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection_matrix(aspect) @ self.view_matrix()

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel coordinates ``(..., 2)`` (x right, y down from the top-left) of world points ``(..., 3)``."""
        points = np.asarray(points, dtype=np.float64)
        homo = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], axis=-1)
        clip = homo @ self.view_projection(width / height).T
        ndc = clip[..., :2] / clip[..., 3:4]
        return np.stack([(ndc[..., 0] + 1) * width / 2, (1 - ndc[..., 1]) * height / 2], axis=-1)

    def ray(self, x: float, y: float, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """The line under pixel ``(x, y)`` (y down): a world point on it and its unit direction, into the view.

        The inverse of :meth:`project`: every point of the line projects to ``(x, y)``. In
        perspective the line starts at the eye; in orthographic views all lines are parallel.
        """
        nx, ny = 2.0 * x / width - 1.0, 1.0 - 2.0 * y / height
        tan_v = math.tan(self.fov_y / 2)
        across, up = nx * tan_v * width / height * self.right, ny * tan_v * self.up
        forward = -self.offset
        if self.ortho:
            return self.eye + self.distance * (across + up), forward
        direction = forward + across + up
        return self.eye, direction / np.linalg.norm(direction)

    def on_plane(self, x: float, y: float, width: int, height: int, point: np.ndarray) -> np.ndarray:
        """Where the line under pixel ``(x, y)`` meets the plane through ``point`` facing the camera."""
        origin, direction = self.ray(x, y, width, height)
        normal = -self.offset
        return origin + direction * (float((np.asarray(point, float) - origin) @ normal) / float(direction @ normal))


def _fit_axis(
    x: np.ndarray, z: np.ndarray, r: np.ndarray, t: float, at: float | None, ortho: bool
) -> tuple[float, float]:
    """The eye's place across one axis of the view and how far back it must be, for spheres to be in view.

    ``x``: the spheres' coordinates along the axis (right or up), ``z``: along the view's back axis,
    ``r``: radii, ``t``: the tangent of the half-view along the axis less the margin. In perspective
    a sphere is inside the side plane at ``+t`` when ``t (e - z) - (x - a) >= r sqrt(1 + t^2)`` for an
    eye at ``a`` across and ``e`` back, and likewise at ``-t``: the two nearest planes give
    ``e >= (P - a) / t`` and ``e >= (Q + a) / t``, least at ``a = (P - Q) / 2`` (``at``: a given
    ``a``). Orthographic views are boxes: ``e`` is then the half-width needed, over ``t``.
    """
    if ortho:
        a = float(x.max() + x.min()) / 2 if at is None else at
        return a, float(np.max(np.abs(x - a) + r)) / t
    s = r * math.sqrt(1.0 + t * t)
    p, q = float(np.max(x + t * z + s)), float(np.max(-x + t * z + s))
    a = (p - q) / 2 if at is None else at
    return a, max(p - a, q + a) / t


def aim(
    camera: Camera,
    points: np.ndarray,
    anchors: np.ndarray,
    aspect: float,
    *,
    azimuth: float = 30.0,
    elevation: float = 15.0,
    ortho: bool = False,
    margin: float = 1.15,
    radius: np.ndarray | float = 0.0,
    follow: bool = False,
    target: np.ndarray | None = None,
    distance: float | None = None,
) -> None:
    """Point a render's camera at what it shows, and make that its home.

    It looks from ``azimuth`` and ``elevation`` (degrees) and fits ``points`` ``(K, M, 3)``
    (spheres of ``radius``) at the K moments it shows while it moves with ``anchors``
    ``(K, 3)`` (:meth:`Camera.fit_moving`; ``follow``: the target is the anchor, a joint). A
    ``target`` holds the camera still there, at the distance that shows every moment; a
    ``distance`` replaces the fitted one.
    """
    camera.azimuth, camera.elevation = math.radians(azimuth), math.radians(elevation)
    camera.orbit(0.0, 0.0)  # clamps the elevation
    camera.ortho = ortho
    if target is not None:
        camera.target = np.asarray(target, dtype=np.float64)
        camera.fit(points, aspect, margin, radius=radius, keep_target=True)
    else:
        camera.fit_moving(points, anchors, aspect, margin, radius=radius, on_anchor=follow)
    if distance is not None:
        camera.distance = float(distance)
    camera.set_home()
