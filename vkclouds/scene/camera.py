"""Camera maths in numpy: view and Vulkan projection (y down in NDC, depth 0..1), frustum planes.

World space is right-handed with y up; yaw 0 looks down -z, positive yaw turns right (to +x),
positive pitch looks up. Matrices are row-major here and go to GLSL transposed (column-major).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 1.0, 0.0])


def direction(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    y, p = math.radians(yaw_deg), math.radians(pitch_deg)
    return np.array([math.sin(y) * math.cos(p), math.sin(p), -math.cos(y) * math.cos(p)])


def yaw_pitch(forward) -> tuple[float, float]:
    f = np.asarray(forward, np.float64)
    f = f / np.linalg.norm(f)
    return math.degrees(math.atan2(f[0], -f[2])), math.degrees(math.asin(max(-1.0, min(1.0, f[1]))))


def _cross(a, b) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]], np.float64)


@functools.lru_cache(maxsize=8)
def _from_config(cls, cam):
    return cls._from_config(cam)


@dataclass(frozen=True)
class Camera:
    position: tuple[float, float, float]
    yaw: float
    pitch: float
    fov: float = 60.0  # vertical, degrees
    near: float = 0.1
    far: float = 2000.0
    # explicit (right, up, forward) axes instead of yaw/pitch: cube-map faces, which look straight
    # up or down and are mirrored (a cube map is seen from inside: +X's right is -z)
    axes: tuple | None = None

    @classmethod
    def from_config(cls, cam) -> Camera:
        try:
            return _from_config(cls, cam)
        except TypeError:  # an unhashable stand-in for the camera section
            return _from_config.__wrapped__(cls, cam)

    @classmethod
    def _from_config(cls, cam) -> Camera:
        if cam.look_at is not None:
            yaw, pitch = yaw_pitch(np.subtract(cam.look_at, cam.position))
        else:
            yaw, pitch = cam.yaw, cam.pitch
        return cls(tuple(float(x) for x in cam.position), yaw, pitch, cam.fov, cam.near, cam.far)

    @property
    def pos(self) -> np.ndarray:
        return np.asarray(self.position, np.float64)

    @property
    def forward(self) -> np.ndarray:
        if self.axes is not None:
            return np.asarray(self.axes[2], np.float64)
        return direction(self.yaw, self.pitch)

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, forward); the scene is rendered with it every frame, so no np.cross (its
        overhead is 30 us a call)."""
        if self.axes is not None:
            return tuple(np.asarray(a, np.float64) for a in self.axes)
        f = self.forward
        r = _cross(f, UP)
        r /= math.sqrt(float(r @ r))
        return r, _cross(r, f), f

    def view(self) -> np.ndarray:
        r, u, f = self.basis()
        p = self.pos
        return np.array(
            [
                [r[0], r[1], r[2], -r @ p],
                [u[0], u[1], u[2], -u @ p],
                [-f[0], -f[1], -f[2], f @ p],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )

    def projection(self, aspect: float) -> np.ndarray:
        """Vulkan clip space: x right, y down, depth 0 at near and 1 at far."""
        t = 1.0 / math.tan(math.radians(self.fov) / 2)
        n, fa = self.near, self.far
        return np.array(
            [
                [t / aspect, 0.0, 0.0, 0.0],
                [0.0, -t, 0.0, 0.0],
                [0.0, 0.0, fa / (n - fa), n * fa / (n - fa)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection(aspect) @ self.view()

    def focal_px(self, height: int) -> float:
        """Pixels per unit of (size / distance): projected length = size * focal_px / distance."""
        return height / 2 / math.tan(math.radians(self.fov) / 2)

    def project(self, points, width: int, height: int) -> np.ndarray:
        """World points (..., 3) to pixel coordinates (..., 2) and depth (..., 1); w <= 0 gives nan."""
        pts = np.asarray(points, np.float64)
        h = np.concatenate([pts, np.ones(pts.shape[:-1] + (1,))], -1) @ self.view_projection(width / height).T
        w = h[..., 3:4]
        with np.errstate(invalid="ignore", divide="ignore"):
            ndc = np.where(w > 0, h[..., :3] / w, np.nan)
        px = (ndc[..., 0:1] * 0.5 + 0.5) * width
        py = (ndc[..., 1:2] * 0.5 + 0.5) * height
        return np.concatenate([px, py, ndc[..., 2:3]], -1)


def frustum_planes(view_proj: np.ndarray) -> np.ndarray:
    """Six planes (a, b, c, d), inside where a*x + b*y + c*z + d >= 0, normalised; Vulkan depth 0..1."""
    m = view_proj
    planes = np.array([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[2], m[3] - m[2]])
    return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)


def boxes_visible(planes: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Which axis-aligned boxes (M, 3) x (M, 3) are not entirely outside any plane."""
    n = planes[:, :3]
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    # the signed distance of the box corner farthest along each plane normal: centre . n plus
    # half-extent . |n| (two small matrix products, no (M, 6, 3) temporary)
    dist = (lo + hi) @ (0.5 * n.T) + (hi - lo) @ (0.5 * np.abs(n).T) + planes[:, 3]
    return np.all(dist >= 0, axis=1)


# Cube-map faces in the order and orientation Vulkan and KTX2 use (+X -X +Y -Y +Z -Z; the
# spec's face selection: column s and row t of a face run along sc and tc of its major axis).
# Per face: (name, right = +sc, up = -tc, forward = the major axis).
CUBE_FACES = (
    ("px", (0, 0, -1), (0, 1, 0), (1, 0, 0)),
    ("nx", (0, 0, 1), (0, 1, 0), (-1, 0, 0)),
    ("py", (1, 0, 0), (0, 0, -1), (0, 1, 0)),
    ("ny", (1, 0, 0), (0, 0, 1), (0, -1, 0)),
    ("pz", (1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ("nz", (-1, 0, 0), (0, 1, 0), (0, 0, -1)),
)


def face_cameras(position, near: float, far: float) -> list[tuple[str, Camera]]:
    """Six 90-degree cameras at ``position``, one per cube face."""
    return [(name, Camera(tuple(float(x) for x in position), 0.0, 0.0, 90.0, near, far, axes=(r, u, f))) for name, r, u, f in CUBE_FACES]


def cube_lookup(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face index, column s and row t in 0..1 of directions (..., 3): the spec's face selection."""
    d = np.asarray(dirs, np.float64)
    ax = np.abs(d)
    major = np.argmax(ax, axis=-1)
    face = np.where(d[..., 0] >= 0, 0, 1)
    face = np.where(major == 1, np.where(d[..., 1] >= 0, 2, 3), face)
    face = np.where(major == 2, np.where(d[..., 2] >= 0, 4, 5), face)
    s = np.zeros(d.shape[:-1])
    t = np.zeros(d.shape[:-1])
    for i, (_, r, u, f) in enumerate(CUBE_FACES):
        m = face == i
        if not m.any():
            continue
        dm = d[m]
        ma = dm @ np.asarray(f, np.float64)
        s[m] = (dm @ np.asarray(r, np.float64) / ma + 1) / 2
        t[m] = (-(dm @ np.asarray(u, np.float64)) / ma + 1) / 2
    return face, s, t
