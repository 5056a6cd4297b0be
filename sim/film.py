"""Synthetic camera footage of marked blocks, rendered in pybullet, with the ground truth.

What a webcam over a table would film while a person demonstrates: blocks with their ArUco
markers on top (sim.markers), table markers for calibration, a camera looking down at an angle,
a hand that covers a block now and then, and what cameras add: motion blur on what moves,
optics blur, sensor noise, changing light and a darker rim; the video codec adds its own loss.
The tests and bench/tracker.py track this footage and compare with the truth.

Rendering is pybullet's TinyRenderer (DIRECT, no GPU). The still part of the scene (table,
table markers, blocks that do not move in this shot) is rendered once and each frame renders
only what moves, composited by depth: a frame costs a fraction of a full render.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pybullet
from pybullet_utils import bullet_client

from agent.bus.messages import ObjectPose, ScenePoses
from sim.markers import BlockMarkers, TableMarkers, face_texture
from sim.scene import colour_rgb
from sim.world import _quiet_stdout

TABLE_RGB = (0.74, 0.62, 0.46)
"""A light wooden table top."""
FLOOR_RGB = (0.32, 0.33, 0.36)
SKIN_RGB = (0.86, 0.64, 0.52)
ARM_LENGTH = 0.3
"""Forearm, metres."""
ARM_RISE = math.radians(25.0)
"""The forearm rises this steeply from the palm."""
_PARK = (0.0, 0.0, -20.0)
"""Where hidden bodies wait, far below the camera."""


@dataclass(frozen=True, slots=True)
class FilmCamera:
    """A pinhole camera looking at the table (pybullet's yaw/pitch/distance convention)."""

    width: int = 640
    height: int = 480
    fov_deg: float = 50.0
    """Vertical field of view, degrees."""
    distance: float = 1.05
    """Metres from the target."""
    yaw_deg: float = 15.0
    pitch_deg: float = -55.0
    """Below the horizon; -90 looks straight down."""
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def view(self) -> list[float]:
        return pybullet.computeViewMatrixFromYawPitchRoll(list(self.target), self.distance, self.yaw_deg,
                                                          self.pitch_deg, 0.0, 2)

    @property
    def projection(self) -> list[float]:
        return pybullet.computeProjectionMatrixFOV(self.fov_deg, self.width / self.height, 0.05, 10.0)

    @property
    def camera_matrix(self) -> np.ndarray:
        """K of the rendered images, pixels."""
        f = (self.height / 2) / math.tan(math.radians(self.fov_deg) / 2)
        # OpenCV puts pixel centres on integers, OpenGL on halves: the image's middle is at (w - 1) / 2
        return np.array([[f, 0, (self.width - 1) / 2], [0, f, (self.height - 1) / 2], [0, 0, 1]])

    @property
    def position(self) -> np.ndarray:
        """The camera's centre in the table frame, metres."""
        view = np.array(self.view).reshape(4, 4).T  # pybullet matrices are column-major
        return np.linalg.inv(view)[:3, 3]

    def pixel(self, xyz: Sequence[float]) -> np.ndarray:
        """Where a table point appears in the image (pixels, x right, y down)."""
        view = np.array(self.view).reshape(4, 4).T
        p = view @ np.array([*xyz, 1.0])
        # OpenGL camera: looks down -z, y up
        k = self.camera_matrix
        return np.array([k[0, 0] * p[0] / -p[2] + k[0, 2], -k[1, 1] * p[1] / -p[2] + k[1, 2]])


@dataclass(frozen=True, slots=True)
class Hand:
    """A hand over the table: a palm and a forearm reaching in from `from_yaw`."""

    x: float
    y: float
    z: float = 0.09
    """Height of the palm's centre, metres."""
    from_yaw: float = -math.pi / 2
    """Direction the arm comes from, radians (default: from the south, the camera's side)."""


@dataclass(frozen=True, slots=True)
class Shot:
    """One frame to film."""

    t: float
    """Seconds."""
    blocks: Mapping[str, tuple[float, float, float]]
    """Block id -> x, y (metres), yaw (radians)."""
    hand: Hand | None = None
    loose: tuple[tuple[int, float, float, float], ...] = ()
    """Loose printed markers lying on the table: (marker id, x, y, yaw)."""
    gain: float = 1.0
    """Light level (1 = as rendered)."""

    def truth(self, blocks: BlockMarkers) -> ScenePoses:
        objects = []
        for b in blocks.blocks:
            if b.id in self.blocks:
                x, y, yaw = self.blocks[b.id]
                objects.append(ObjectPose(id=b.id, colour=b.colour, size=b.size, position=(x, y, b.size / 2),
                                          orientation=(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)), yaw=yaw))
        return ScenePoses(t=self.t, objects=tuple(objects))


@dataclass(frozen=True, slots=True)
class Effects:
    """What the camera adds."""

    exposure: float = 0.5
    """Fraction of the frame interval the shutter is open: motion blur length."""
    optics_sigma_px: float = 0.7
    noise_sigma: float = 4.0
    """Sensor noise, grey levels of 255."""
    vignette: float = 0.2
    """Light lost at the image corners."""


def _box_mesh(size: tuple[float, float, float], top_uv: tuple[float, float, float, float],
              side_uv: tuple[float, float]) -> dict:
    """A box centred on the origin whose top face shows the texture's region top_uv = (u0, v0, u1, v1)
    and whose other faces show one texel (their colour)."""
    hx, hy, hz = (s / 2 for s in size)
    faces = [((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (1, 0, 0), (0, -1, 0)),
             ((1, 0, 0), (0, 1, 0), (0, 0, 1)), ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
             ((0, 1, 0), (-1, 0, 0), (0, 0, 1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1))]
    half = np.array([hx, hy, hz])
    vertices, normals, uvs, indices = [], [], [], []
    for k, (n, u, v) in enumerate(faces):
        n, u, v = (np.array(a, dtype=float) for a in (n, u, v))
        base = len(vertices)
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            vertices.append(list(half * (n + a * u + b * v)))
            normals.append(list(n))
            if k == 0:
                u0, v0, u1, v1 = top_uv
                uvs.append([u0 + (u1 - u0) * (a + 1) / 2, v0 + (v1 - v0) * (b + 1) / 2])
            else:
                uvs.append(list(side_uv))
        indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return {"vertices": vertices, "indices": indices, "uvs": uvs, "normals": normals}


def _atlas(face: np.ndarray, rgb: tuple[float, float, float]) -> np.ndarray:
    """RGB texture: the face (grey, square) on the left half, the block's colour on the right."""
    n = face.shape[0]
    out = np.empty((n, 2 * n, 3), dtype=np.uint8)
    # pybullet's v runs up the image: flip so that the face's top row is the block's north edge
    out[:, :n] = face[:, :, None]
    out[:, n:] = np.round(np.array(rgb) * 255).astype(np.uint8)
    return out


@dataclass(slots=True)
class _Body:
    uid: int
    kind: str
    """'block', 'table marker', 'loose', 'hand'."""
    z: float = 0.0


class Film:
    """A pybullet scene of marked blocks and a camera; render(shot) -> BGR image.

    Use as a context manager: DIRECT BulletClient and a folder for the textures, both released
    in __exit__. Blocks not in a shot are parked out of sight."""

    def __init__(self, blocks: BlockMarkers, camera: FilmCamera | None = None, *,
                 table: TableMarkers | None = None, table_size: tuple[float, float] = (1.2, 0.9),
                 effects: Effects | None = None, rng: np.random.Generator | None = None,
                 n_loose: int = 2) -> None:
        self.blocks = blocks
        self.camera = camera or FilmCamera()
        self.table = table
        self.table_size = table_size
        self.effects = effects or Effects()
        self.rng = rng or np.random.default_rng(0)
        self.n_loose = n_loose
        self._client: bullet_client.BulletClient | None = None
        self._tmp: tempfile.TemporaryDirectory | None = None
        self._bodies: dict[str, _Body] = {}
        self._loose: list[int] = []
        self._background: tuple[tuple, np.ndarray, np.ndarray] | None = None
        self._previous: Shot | None = None
        self._light: np.ndarray | None = None
        self._noise: list[np.ndarray] = []

    # --- lifetime ---------------------------------------------------------------------------

    def __enter__(self) -> "Film":
        with _quiet_stdout():
            self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self._tmp = tempfile.TemporaryDirectory(prefix="showme-film-")
        c = self._client
        hx, hy = self.table_size[0] / 2, self.table_size[1] / 2
        floor = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[4, 4, 0.01], rgbaColor=[*FLOOR_RGB, 1])
        self._bodies["floor"] = _Body(c.createMultiBody(0, -1, floor, [0, 0, -0.76]), "floor")
        top = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[hx, hy, 0.02], rgbaColor=[*TABLE_RGB, 1])
        self._bodies["table"] = _Body(c.createMultiBody(0, -1, top, [0, 0, -0.02]), "table")
        for b in self.blocks.blocks:
            face = face_texture(self.blocks.dictionary, b.marker, b.marker_size / b.size)
            self._bodies[f"block:{b.id}"] = _Body(self._textured((b.size,) * 3, face, colour_rgb(b.colour), b.id),
                                                  "block", b.size / 2)
        for m in (self.table.markers if self.table else ()):
            face = face_texture(self.table.dictionary, m.marker, 0.8)
            uid = self._textured((m.size * 1.25, m.size * 1.25, 0.0006), face, (1.0, 1.0, 1.0), f"table{m.marker}")
            self._bodies[f"table:{m.marker}"] = _Body(uid, "table marker", 0.0003)
            c.resetBasePositionAndOrientation(uid, [m.x, m.y, 0.0003], c.getQuaternionFromEuler([0, 0, m.yaw]))
        palm = c.createVisualShape(pybullet.GEOM_SPHERE, radius=0.045, rgbaColor=[*SKIN_RGB, 1])
        arm = c.createVisualShape(pybullet.GEOM_CAPSULE, radius=0.035, length=ARM_LENGTH, rgbaColor=[*SKIN_RGB, 1])
        self._bodies["hand"] = _Body(c.createMultiBody(0, -1, palm, list(_PARK)), "hand")
        self._bodies["arm"] = _Body(c.createMultiBody(0, -1, arm, list(_PARK)), "hand")
        return self

    def __exit__(self, *exc: object) -> None:
        client, self._client = self._client, None
        if client is not None:
            client.disconnect()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
        self._bodies.clear()
        self._loose.clear()
        self._background = None

    def _textured(self, size: tuple[float, float, float], face: np.ndarray, rgb: tuple[float, float, float],
                  name: str) -> int:
        c = self._client
        path = Path(self._tmp.name) / f"{name}.png"
        cv2.imwrite(str(path), _atlas(face, rgb)[:, :, ::-1])
        tex = c.loadTexture(str(path))
        mesh = _box_mesh(size, (0.0, 0.0, 0.5, 1.0), (0.75, 0.5))
        vis = c.createVisualShape(pybullet.GEOM_MESH, rgbaColor=[1, 1, 1, 1], **mesh)
        uid = c.createMultiBody(0, -1, vis, list(_PARK))
        c.changeVisualShape(uid, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
        return uid

    def _loose_body(self, k: int, marker: int) -> int:
        while len(self._loose) <= k:
            self._loose.append(-1)
        if self._loose[k] < 0:
            face = face_texture(self.blocks.dictionary, marker, 0.8)
            self._loose[k] = self._textured((0.06, 0.06, 0.0006), face, (1.0, 1.0, 1.0), f"loose{k}-{marker}")
        return self._loose[k]

    # --- rendering --------------------------------------------------------------------------

    def _place(self, shot: Shot, which: set[str]) -> None:
        """Pose the bodies named in `which` as in the shot; park every other movable body."""
        c = self._client
        for b in self.blocks.blocks:
            key = f"block:{b.id}"
            body = self._bodies[key]
            if key in which and b.id in shot.blocks:
                x, y, yaw = shot.blocks[b.id]
                c.resetBasePositionAndOrientation(body.uid, [x, y, body.z], c.getQuaternionFromEuler([0, 0, yaw]))
            else:
                c.resetBasePositionAndOrientation(body.uid, list(_PARK), [0, 0, 0, 1])
        for name in ("hand", "arm"):
            c.resetBasePositionAndOrientation(self._bodies[name].uid, list(_PARK), [0, 0, 0, 1])
        if "hand" in which and shot.hand is not None:
            h = shot.hand
            # the capsule's axis is its z: turn it to point from the palm up towards the person
            axis = np.array([math.cos(ARM_RISE) * math.cos(h.from_yaw), math.cos(ARM_RISE) * math.sin(h.from_yaw),
                             math.sin(ARM_RISE)])
            centre = np.array([h.x, h.y, h.z]) + axis * (ARM_LENGTH / 2 + 0.03)
            orn = c.getQuaternionFromEuler([0, math.pi / 2 - ARM_RISE, h.from_yaw])
            c.resetBasePositionAndOrientation(self._bodies["hand"].uid, [h.x, h.y, h.z], [0, 0, 0, 1])
            c.resetBasePositionAndOrientation(self._bodies["arm"].uid, list(centre), orn)
        for k, uid in enumerate(self._loose):
            c.resetBasePositionAndOrientation(uid, list(_PARK), [0, 0, 0, 1])
        if "loose" in which:
            for k, (marker, x, y, yaw) in enumerate(shot.loose):
                uid = self._loose_body(k, marker)
                c.resetBasePositionAndOrientation(uid, [x, y, 0.0003], c.getQuaternionFromEuler([0, 0, yaw]))
        for name in ("table", "floor"):
            z = -0.02 if name == "table" else -0.76
            c.resetBasePositionAndOrientation(self._bodies[name].uid, [0, 0, z] if "still" in which else list(_PARK),
                                              [0, 0, 0, 1])
        for key, body in self._bodies.items():
            if body.kind == "table marker":
                m = self.table.by_marker[int(key.split(":")[1])]
                pos = [m.x, m.y, body.z] if "still" in which else list(_PARK)
                c.resetBasePositionAndOrientation(body.uid, pos, c.getQuaternionFromEuler([0, 0, m.yaw]))

    def _render(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cam = self.camera
        w, h, rgba, depth, seg = self._client.getCameraImage(
            cam.width, cam.height, viewMatrix=cam.view, projectionMatrix=cam.projection,
            renderer=pybullet.ER_TINY_RENDERER, lightDirection=[0.4, -0.6, 1.0], shadow=0)
        rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (h, w, 4))[:, :, :3]
        return (np.ascontiguousarray(rgb), np.reshape(np.asarray(depth, dtype=np.float32), (h, w)),
                np.reshape(np.asarray(seg, dtype=np.int32), (h, w)))

    def _moving(self, shot: Shot) -> set[str]:
        prev = self._previous
        moving = set()
        for obj, pose in shot.blocks.items():
            if prev is None or prev.blocks.get(obj) != pose:
                moving.add(obj)
        return moving

    def render(self, shot: Shot, *, moving: Iterable[str] | None = None) -> np.ndarray:
        """The camera's BGR image of the shot, effects included. Blocks in `moving` (default: those
        whose pose changed since the previous shot) are rendered each frame and motion blurred; the
        others come from the cached still background."""
        if self._client is None:
            raise RuntimeError("use the Film in a `with Film(...) as film:` block")
        moving = set(self._moving(shot) if moving is None else moving)
        still = tuple(sorted((obj, pose) for obj, pose in shot.blocks.items() if obj not in moving)) + shot.loose
        if self._background is None or self._background[0] != still:
            self._place(shot, {"still", "loose"} | {f"block:{o}" for o in shot.blocks if o not in moving})
            rgb, depth, _ = self._render()
            self._background = (still, rgb.astype(np.float32), depth)
        _, bg, bg_depth = self._background
        out = bg.copy()
        dynamic = {f"block:{o}" for o in moving}
        if shot.hand is not None:
            dynamic.add("hand")
        if dynamic:
            self._place(shot, dynamic)
            rgb, depth, seg = self._render()
            front = (seg >= 0) & (depth < bg_depth)
            for uid, velocity in self._velocities(shot, moving):
                ys, xs = np.nonzero(front & (seg == uid))
                if ys.size == 0:
                    continue
                blur = velocity * self.effects.exposure
                pad = int(math.ceil(float(np.hypot(*blur)))) + 2
                y0, y1 = max(0, ys.min() - pad), min(out.shape[0], ys.max() + pad + 1)
                x0, x1 = max(0, xs.min() - pad), min(out.shape[1], xs.max() + pad + 1)
                mask = (front[y0:y1, x0:x1] & (seg[y0:y1, x0:x1] == uid)).astype(np.float32)
                layer = rgb[y0:y1, x0:x1].astype(np.float32) * mask[:, :, None]
                kernel = _line_kernel(blur)
                if kernel is not None:
                    mask = cv2.filter2D(mask, -1, kernel)
                    layer = cv2.filter2D(layer, -1, kernel)
                crop = out[y0:y1, x0:x1]
                crop *= 1 - mask[:, :, None]
                crop += layer
        img = self._camera_effects(out, shot.gain)
        self._previous = shot
        return img[:, :, ::-1].copy()

    def _velocities(self, shot: Shot, moving: set[str]) -> list[tuple[int, np.ndarray]]:
        """(pybullet body, image velocity in pixels per frame) of every rendered moving body."""
        prev = self._previous
        out = []
        for b in self.blocks.blocks:
            if b.id in moving and b.id in shot.blocks:
                x, y, _ = shot.blocks[b.id]
                px, py, _ = prev.blocks.get(b.id, shot.blocks[b.id]) if prev else shot.blocks[b.id]
                v = self.camera.pixel((x, y, b.size)) - self.camera.pixel((px, py, b.size))
                out.append((self._bodies[f"block:{b.id}"].uid, v))
        if shot.hand is not None:
            h = shot.hand
            ph = prev.hand if prev is not None and prev.hand is not None else h
            v = self.camera.pixel((h.x, h.y, h.z)) - self.camera.pixel((ph.x, ph.y, ph.z))
            out.extend((self._bodies[name].uid, v) for name in ("hand", "arm"))
        return out

    def _camera_effects(self, rgb: np.ndarray, gain: float) -> np.ndarray:
        fx = self.effects
        h, w = rgb.shape[:2]
        if self._light is None or self._light.shape[:2] != (h, w):
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
            r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
            self._light = np.repeat((1.0 - fx.vignette * r2 / 2)[:, :, None], 3, axis=2).astype(np.float32)
            # a few fields of sensor noise, drawn once and shifted at random each frame
            self._noise = [self.rng.normal(0.0, fx.noise_sigma, size=(h + 16, w + 16, 3)).astype(np.float32)
                           for _ in range(4)] if fx.noise_sigma > 0 else []
        if fx.optics_sigma_px > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), fx.optics_sigma_px)
        rgb = cv2.multiply(rgb, self._light, scale=float(gain))
        if self._noise:
            field = self._noise[int(self.rng.integers(len(self._noise)))]
            dy, dx = (int(v) for v in self.rng.integers(0, 16, size=2))
            rgb = cv2.add(rgb, field[dy:dy + h, dx:dx + w])
        np.clip(rgb, 0, 255, out=rgb)
        return rgb.astype(np.uint8)


def _line_kernel(v: np.ndarray) -> np.ndarray | None:
    """A normalised line kernel along v (pixels), or None when shorter than a pixel."""
    length = float(np.hypot(*v))
    if length < 1.0:
        return None
    n = int(math.ceil(length)) | 1
    k = np.zeros((n, n), np.float32)
    c = n // 2
    for s in np.linspace(-0.5, 0.5, 4 * n):
        k[int(round(c + s * v[1])), int(round(c + s * v[0]))] = 1.0
    return k / k.sum()


def write_video(path: str | Path, images: Iterable[np.ndarray], fps: float) -> int:
    """Write BGR images as an MPEG-4 video (.mp4) or Motion-JPEG (.avi); returns frames written."""
    path = Path(path)
    fourcc = {".mp4": "mp4v", ".avi": "MJPG"}.get(path.suffix.lower())
    if fourcc is None:
        raise ValueError(f"{path}: write a .mp4 or an .avi")
    writer = None
    n = 0
    try:
        for img in images:
            if writer is None:
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (img.shape[1], img.shape[0]))
                if not writer.isOpened():
                    raise OSError(f"{path}: OpenCV cannot write {fourcc} video here")
            writer.write(img)
            n += 1
    finally:
        if writer is not None:
            writer.release()
    return n


# --- demonstrations to film -------------------------------------------------------------------------

def _ease(s: np.ndarray) -> np.ndarray:
    """0..1 -> 0..1, starting and stopping gently like a hand."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(s, 0.0, 1.0))


@dataclass(frozen=True, slots=True)
class Script:
    """Shots and what happens in them."""

    shots: tuple[Shot, ...]
    hidden: dict[str, np.ndarray] = field(default_factory=dict)
    """Block id -> per shot, whether the hand covers its marker (from the script, not the image)."""
    fps: float = 30.0


def around_script(*, mover: str, landmark: str, still: Mapping[str, tuple[float, float, float]] = (),
                  centre: tuple[float, float] = (0.0, 0.0), radius: float = 0.15, start_deg: float = 180.0,
                  turn_deg: float = -360.0, seconds: float = 6.0, rest_s: float = 0.7, fps: float = 20.0,
                  cover: tuple[float, float] | None = (0.45, 0.58),
                  loose: Sequence[tuple[float, float]] = ((0.25, 0.3),), loose_marker: int = -1,
                  dim: tuple[float, float] | None = (0.3, 0.6), dim_to: float = 0.65, spin: float = 0.5) -> Script:
    """The mover goes round the landmark once (clockwise for a negative turn), with rests before
    and after, pushed by a hand that comes from the north (the far side from the camera).

    `cover`: from and to (fractions of the motion) the hand holds the mover from above, covering
    its marker (it moves over in 3 frames, partly covering it). `loose`: windows (fractions of
    the whole) in which a printed copy of a marker (`loose_marker`, -1: the mover's own, which
    film() fills in) lies on the table far from the mover: a false detection. `dim`: from and
    to (fractions of the whole) the light dims to `dim_to` and back. The mover turns `spin`
    times the angle it goes round."""
    n_rest = int(round(rest_s * fps))
    n_move = int(round(seconds * fps))
    n = 2 * n_rest + n_move
    s = _ease((np.arange(n) - n_rest) / max(1, n_move - 1))
    angle = np.radians(start_deg + turn_deg * s)
    still = dict(still)
    hidden = np.zeros(n, dtype=bool)
    shots = []
    for i in range(n):
        x, y = centre[0] + radius * math.cos(angle[i]), centre[1] + radius * math.sin(angle[i])
        turned = spin * (angle[i] - angle[0])
        yaw = math.atan2(math.sin(turned), math.cos(turned))
        poses = {**still, landmark: (centre[0], centre[1], 0.0), mover: (x, y, yaw)}
        frac_move = (i - n_rest) / max(1, n_move - 1)
        hand = None
        if 0 <= frac_move <= 1:
            over = 0.0  # 0: the palm pushes beside the block, on its north side; 1: it holds it from above
            if cover is not None:
                step = 1.0 / max(1, n_move - 1)
                over = float(np.clip(min(frac_move - cover[0], cover[1] - frac_move) / (3 * step) + 1.0, 0.0, 1.0))
            hidden[i] = over >= 1.0
            hand = Hand(x, y + 0.095 * (1 - over), 0.035 + 0.04 * over, from_yaw=math.pi / 2)
        frac = i / max(1, n - 1)
        pieces = ()
        if any(a <= frac <= b for a, b in loose):
            far = (centre[0] - 2.3 * radius * math.cos(angle[i]), centre[1] + 1.5 * radius)
            pieces = ((loose_marker, far[0], far[1], 0.4),)
        gain = 1.0
        if dim is not None and dim[0] <= frac <= dim[1]:
            gain = 1.0 - (1.0 - dim_to) * math.sin(math.pi * (frac - dim[0]) / (dim[1] - dim[0]))
        shots.append(Shot(t=i / fps, blocks=poses, hand=hand, loose=pieces, gain=gain))
    return Script(shots=tuple(shots), hidden={mover: hidden}, fps=fps)


def film(blocks: BlockMarkers, script: Script, path: str | Path, *, camera: FilmCamera | None = None,
         table: TableMarkers | None = None, rng: np.random.Generator | None = None,
         effects: Effects | None = None) -> list[ScenePoses]:
    """Render the script to a video file; returns the ground truth, one frame per shot. A loose
    marker id of -1 means the first moving block's marker."""
    truth = []
    with Film(blocks, camera, table=table, rng=rng, effects=effects) as f:
        def images():
            for shot in script.shots:
                if any(m < 0 for m, *_ in shot.loose):
                    mover = next(iter(script.hidden), blocks.blocks[0].id)
                    marker = next(b.marker for b in blocks.blocks if b.id == mover)
                    shot = Shot(shot.t, shot.blocks, shot.hand,
                                tuple((marker if m < 0 else m, x, y, yaw) for m, x, y, yaw in shot.loose), shot.gain)
                truth.append(shot.truth(blocks))
                yield f.render(shot)
        write_video(path, images(), script.fps)
    return truth


# --- comparing a tracker with the truth -------------------------------------------------------------

@dataclass(frozen=True, slots=True, eq=False)
class TrackingErrors:
    """A tracked stream against the ground truth, frame by frame (same t)."""

    position: np.ndarray
    """Distance from the truth of every observed pose, block sizes, shape (n_observed,)."""
    yaw_deg: np.ndarray
    """Yaw error of every observed pose, degrees, shape (n_observed,)."""
    observed: dict[str, float]
    """Per block, the fraction of frames in which it was published as observed."""
    n_frames: int

    @property
    def worst(self) -> float:
        """The largest error of an observed pose, block sizes (a false jump shows here)."""
        return float(self.position.max()) if self.position.size else 0.0

    def summary(self) -> dict[str, float]:
        p, y = self.position, self.yaw_deg
        return {"position_median_blocks": float(np.median(p)), "position_p95_blocks": float(np.percentile(p, 95)),
                "position_max_blocks": self.worst, "yaw_median_deg": float(np.median(y)),
                "yaw_p95_deg": float(np.percentile(y, 95)),
                **{f"observed_{k}": v for k, v in self.observed.items()}}


def tracking_errors(tracked: Sequence[ScenePoses], truth: Sequence[ScenePoses]) -> TrackingErrors:
    """Errors of the observed poses of `tracked` against `truth` (positions in block sizes of
    each block); ValueError when the frames do not line up."""
    if len(tracked) != len(truth):
        raise ValueError(f"{len(tracked)} tracked frames for {len(truth)} true ones")
    pos, yaw = [], []
    seen: dict[str, int] = {o.id: 0 for o in truth[0].objects} if truth else {}
    for got, want in zip(tracked, truth):
        if not math.isclose(got.t, want.t, abs_tol=1e-6):
            raise ValueError(f"a tracked frame at t={got.t} against a true one at t={want.t}")
        true = {o.id: o for o in want.objects}
        for o in got.objects:
            if not o.observed or o.id not in true:
                continue
            t = true[o.id]
            pos.append(math.dist(o.position[:2], t.position[:2]) / t.size)
            yaw.append(abs(math.degrees(math.atan2(math.sin(o.yaw - t.yaw), math.cos(o.yaw - t.yaw)))))
            seen[o.id] = seen.get(o.id, 0) + 1
    n = len(truth)
    return TrackingErrors(np.array(pos), np.array(yaw), {k: v / max(1, n) for k, v in seen.items()}, n)
