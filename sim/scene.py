"""Scene descriptions (docs/scene.md): table and blocks as frozen values, JSON, checks, random scenes.

Pure: stdlib + numpy only. Randomness comes in as `rng: np.random.Generator`.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

SCENE_SCHEMA = 1
"""Version of the scene JSON document (docs/scene.md)."""

PALETTE: Mapping[str, tuple[float, float, float]] = {
    "red": (0.85, 0.12, 0.12),
    "green": (0.15, 0.65, 0.2),
    "blue": (0.15, 0.3, 0.85),
    "yellow": (0.95, 0.85, 0.1),
    "orange": (0.98, 0.55, 0.05),
    "purple": (0.55, 0.2, 0.7),
    "cyan": (0.1, 0.8, 0.85),
    "magenta": (0.9, 0.2, 0.7),
    "brown": (0.5, 0.3, 0.12),
    "pink": (0.98, 0.6, 0.72),
    "white": (0.95, 0.95, 0.95),
    "black": (0.1, 0.1, 0.1),
    "grey": (0.5, 0.5, 0.5),
}
"""Named block colours, RGB in [0, 1]; the order is the order random scenes draw from."""

ID_PATTERN = re.compile(r"[a-z0-9_-]+")
"""Object ids: lower-case letters, digits, '_' and '-' (they go into zenoh keys and logs)."""

_HEX_COLOUR = re.compile(r"#[0-9a-fA-F]{6}")

MIN_BLOCK_SIZE = 0.01
"""Smallest block edge in metres."""
MAX_BLOCK_SIZE = 0.3
"""Largest block edge in metres."""
MAX_TABLE_SIDE = 10.0
"""Largest table side in metres."""
TOUCH_TOLERANCE = 1e-6
"""Metres of overlap still counted as touching: blocks may touch, not interpenetrate."""


class SceneError(ValueError):
    """A scene that cannot exist (overlapping blocks, blocks off the table, bad fields), with the reason."""


def colour_rgb(colour: str) -> tuple[float, float, float]:
    """RGB in [0, 1] of a palette name or a '#rrggbb' string."""
    if colour in PALETTE:
        return PALETTE[colour]
    if isinstance(colour, str) and _HEX_COLOUR.fullmatch(colour):
        return tuple(int(colour[i:i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]
    raise SceneError(f"colour must be one of {', '.join(PALETTE)} or '#rrggbb', got {colour!r}")


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise SceneError(f"{where} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise SceneError(f"{where} must be finite, got {value!r}")
    return out


def _pair(value: Any, where: str) -> tuple[float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or len(value) != 2:
        raise SceneError(f"{where} must be a pair of numbers [x, y], got {value!r}")
    return (_number(value[0], f"{where}[0]"), _number(value[1], f"{where}[1]"))


@dataclass(frozen=True, slots=True)
class Table:
    """The table: a rectangle centred on the origin of the table frame, its top at z = 0."""

    size: tuple[float, float] = (1.2, 0.9)
    """Extent in metres along x (east) and y (north)."""

    def __post_init__(self) -> None:
        size = _pair(self.size, "table.size")
        for axis, side in zip("xy", size):
            if not 0 < side <= MAX_TABLE_SIDE:
                raise SceneError(f"table.size along {axis} must be in (0, {MAX_TABLE_SIDE}] m, got {side}")
        object.__setattr__(self, "size", size)

    @property
    def half(self) -> tuple[float, float]:
        return (self.size[0] / 2, self.size[1] / 2)


@dataclass(frozen=True, slots=True)
class Block:
    """A cube resting on the table."""

    id: str
    """Object id, matching ID_PATTERN; random scenes use the colour name."""
    colour: str
    """A PALETTE name or '#rrggbb'."""
    size: float
    """Edge of the cube in metres."""
    position: tuple[float, float]
    """x, y of the cube's centre in metres in the table frame; z is size / 2 (it rests on the table)."""
    yaw: float = 0.0
    """Rotation about z in radians, counter-clockwise seen from above (x towards y)."""

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not ID_PATTERN.fullmatch(self.id):
            raise SceneError(f"object id must match [a-z0-9_-]+, got {self.id!r}")
        where = f"object {self.id!r}"
        if not isinstance(self.colour, str):
            raise SceneError(f"{where}: colour must be a string, got {self.colour!r}")
        try:
            colour_rgb(self.colour)
        except SceneError as err:
            raise SceneError(f"{where}: {err}") from None
        size = _number(self.size, f"{where}: size")
        if not MIN_BLOCK_SIZE <= size <= MAX_BLOCK_SIZE:
            raise SceneError(f"{where}: size must be in [{MIN_BLOCK_SIZE}, {MAX_BLOCK_SIZE}] m, got {size}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "position", _pair(self.position, f"{where}: position"))
        object.__setattr__(self, "yaw", _number(self.yaw, f"{where}: yaw"))

    @property
    def z(self) -> float:
        """Height of the centre above the table top, metres."""
        return self.size / 2

    def moved(self, x: float, y: float, yaw: float | None = None) -> "Block":
        return replace(self, position=(float(x), float(y)), yaw=self.yaw if yaw is None else float(yaw))

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "colour": self.colour, "size": self.size,
                "position": [round(self.position[0], 6), round(self.position[1], 6)],
                "yaw": round(self.yaw, 6)}


@dataclass(frozen=True, slots=True)
class Scene:
    """A table with blocks. Construction checks each field; `check_scene` checks the geometry."""

    table: Table = field(default_factory=Table)
    """The table."""
    block_size: float = 0.05
    """Default block edge in metres (the learner's unit of distance)."""
    objects: tuple[Block, ...] = ()
    """The blocks, ids unique."""

    def __post_init__(self) -> None:
        size = _number(self.block_size, "block_size")
        if not MIN_BLOCK_SIZE <= size <= MAX_BLOCK_SIZE:
            raise SceneError(f"block_size must be in [{MIN_BLOCK_SIZE}, {MAX_BLOCK_SIZE}] m, got {size}")
        object.__setattr__(self, "block_size", size)
        objects = tuple(self.objects)
        seen: set[str] = set()
        for obj in objects:
            if not isinstance(obj, Block):
                raise SceneError(f"objects must be Block values, got {obj!r}")
            if obj.id in seen:
                raise SceneError(f"duplicate object id {obj.id!r}")
            seen.add(obj.id)
        object.__setattr__(self, "objects", objects)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(obj.id for obj in self.objects)

    def get(self, obj_id: str) -> Block:
        for obj in self.objects:
            if obj.id == obj_id:
                return obj
        raise SceneError(f"no object {obj_id!r} in the scene; it has {', '.join(self.ids) or 'no objects'}")

    def with_objects(self, objects: Iterable[Block]) -> "Scene":
        return replace(self, objects=tuple(objects))

    def to_json(self) -> dict[str, Any]:
        return {"schema": SCENE_SCHEMA, "table": {"size": list(self.table.size)},
                "block_size": self.block_size, "objects": [obj.to_json() for obj in self.objects]}

    @classmethod
    def from_json(cls, doc: Any) -> "Scene":
        return scene_from_json(doc)


# --- geometry -------------------------------------------------------------------------------

def block_corners(x: float, y: float, yaw: float, size: float) -> np.ndarray:
    """Corners of a square of edge `size` centred on (x, y), rotated by yaw; shape (4, 2), counter-clockwise."""
    h = size / 2
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([x, y])


def _axes(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c, s]), np.array([-s, c])


def separation(a: Block, b: Block) -> float:
    """Signed gap in metres between two blocks seen from above (separating axis test).

    Positive: the largest gap along the four edge normals (a lower bound of the distance,
    exact when faces are parallel); zero: touching; negative: minus the penetration depth.
    """
    ca = block_corners(*a.position, a.yaw, a.size)
    cb = block_corners(*b.position, b.yaw, b.size)
    best = -math.inf
    for axis in (*_axes(a.yaw), *_axes(b.yaw)):
        pa, pb = ca @ axis, cb @ axis
        gap = max(pb.min() - pa.max(), pa.min() - pb.max())
        best = max(best, gap)
    return float(best)


def off_table_by(block: Block, table: Table) -> float:
    """How far in metres the block's footprint reaches past the table edge (<= 0: on the table)."""
    corners = block_corners(*block.position, block.yaw, block.size)
    hx, hy = table.half
    return float(max(np.abs(corners[:, 0]).max() - hx, np.abs(corners[:, 1]).max() - hy))


def check_scene(scene: Scene) -> Scene:
    """The scene itself if it can exist: every block on the table, no two interpenetrating.

    Raises SceneError naming the blocks at fault.
    """
    for obj in scene.objects:
        out = off_table_by(obj, scene.table)
        if out > TOUCH_TOLERANCE:
            raise SceneError(
                f"object {obj.id!r} at ({obj.position[0]:.3f}, {obj.position[1]:.3f}) is off the table "
                f"(by {out * 1000:.1f} mm; the table spans x in ±{scene.table.half[0]:.3f}, "
                f"y in ±{scene.table.half[1]:.3f} m)"
            )
    for i, a in enumerate(scene.objects):
        for b in scene.objects[i + 1:]:
            gap = separation(a, b)
            if gap < -TOUCH_TOLERANCE:
                raise SceneError(
                    f"objects {a.id!r} and {b.id!r} overlap by {-gap * 1000:.1f} mm "
                    f"(centres {math.dist(a.position, b.position) * 1000:.1f} mm apart)"
                )
    return scene


# --- JSON -----------------------------------------------------------------------------------

_TOP_KEYS = {"schema", "table", "block_size", "objects"}
_TABLE_KEYS = {"size"}
_OBJECT_KEYS = {"id", "colour", "size", "position", "yaw"}


def _only_keys(doc: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise SceneError(f"{where}: unknown key{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(map(repr, unknown))}; allowed: {', '.join(sorted(allowed))}")


def scene_from_json(doc: Any, *, check: bool = True) -> Scene:
    """A Scene from its JSON document (docs/scene.md); checked with check_scene unless check=False."""
    if not isinstance(doc, Mapping):
        raise SceneError(f"a scene document is a JSON object, got {type(doc).__name__}")
    _only_keys(doc, _TOP_KEYS, "scene")
    if doc.get("schema") != SCENE_SCHEMA:
        raise SceneError(f"scene schema {doc.get('schema')!r} is not supported; this version reads schema {SCENE_SCHEMA}")
    table_doc = doc.get("table", {})
    if not isinstance(table_doc, Mapping):
        raise SceneError(f"table must be an object like {{\"size\": [1.2, 0.9]}}, got {table_doc!r}")
    _only_keys(table_doc, _TABLE_KEYS, "table")
    table = Table(**({"size": table_doc["size"]} if "size" in table_doc else {}))
    block_size = _number(doc.get("block_size", 0.05), "block_size")
    objects_doc = doc.get("objects", [])
    if not isinstance(objects_doc, list):
        raise SceneError(f"objects must be a list, got {type(objects_doc).__name__}")
    objects = []
    for i, obj in enumerate(objects_doc):
        where = f"objects[{i}]"
        if not isinstance(obj, Mapping):
            raise SceneError(f"{where} must be an object, got {obj!r}")
        _only_keys(obj, _OBJECT_KEYS, where)
        for key in ("id", "colour", "position"):
            if key not in obj:
                raise SceneError(f"{where} lacks field {key!r}")
        try:
            objects.append(Block(id=obj["id"], colour=obj["colour"], size=obj.get("size", block_size),
                                 position=obj["position"], yaw=obj.get("yaw", 0.0)))
        except SceneError as err:
            raise SceneError(f"{where}: {err}") from None
    scene = Scene(table=table, block_size=block_size, objects=tuple(objects))
    return check_scene(scene) if check else scene


def load_scene(path: str | Path) -> Scene:
    """Read and check a scene JSON file; errors name the file."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise SceneError(f"{path}: cannot read: {err.strerror}") from None
    except json.JSONDecodeError as err:
        raise SceneError(f"{path}:{err.lineno}: not JSON: {err.msg}") from None
    except UnicodeDecodeError:
        raise SceneError(f"{path}: not UTF-8 text; a scene is a JSON file") from None
    try:
        return scene_from_json(doc)
    except SceneError as err:
        raise SceneError(f"{path}: {err}") from None


# --- random scenes --------------------------------------------------------------------------

def _fits(candidate: Block, placed: Sequence[Block], table: Table, min_gap: float, margin: float) -> bool:
    if off_table_by(candidate, table) > -margin:
        return False
    return all(separation(candidate, other) >= min_gap for other in placed)


def random_scene(
    rng: np.random.Generator,
    n_blocks: int,
    *,
    table_size: tuple[float, float] = (1.2, 0.9),
    block_size: float = 0.05,
    min_gap: float | None = None,
    margin: float | None = None,
    random_yaw: bool = False,
    colours: Sequence[str] | None = None,
    max_tries: int = 2000,
) -> Scene:
    """A checked scene of `n_blocks` blocks of edge block_size, coloured from PALETTE, ids = colour names.

    Blocks keep at least `min_gap` (default one block size) between them and `margin` (default
    one block size) from the table edge. Raises SceneError when they cannot be placed.
    """
    colours = list(PALETTE if colours is None else colours)
    if not isinstance(n_blocks, (int, np.integer)) or n_blocks < 0:
        raise SceneError(f"n_blocks must be a non-negative integer, got {n_blocks!r}")
    if n_blocks > len(colours):
        raise SceneError(f"n_blocks must be at most {len(colours)} (one block per palette colour), got {n_blocks}")
    min_gap = block_size if min_gap is None else min_gap
    margin = block_size if margin is None else margin
    table = Table(size=table_size)
    chosen = [colours[i] for i in rng.choice(len(colours), size=n_blocks, replace=False)]
    placed: list[Block] = []
    hx, hy = table.half
    for colour in chosen:
        for _ in range(max_tries):
            x, y = rng.uniform(-hx, hx), rng.uniform(-hy, hy)
            yaw = float(rng.uniform(-math.pi / 4, math.pi / 4)) if random_yaw else 0.0
            candidate = Block(id=colour, colour=colour, size=block_size, position=(float(x), float(y)), yaw=yaw)
            if _fits(candidate, placed, table, min_gap, margin):
                placed.append(candidate)
                break
        else:
            raise SceneError(f"could not place block {colour!r} after {max_tries} tries: "
                             f"{n_blocks} blocks of {block_size} m with gaps of {min_gap} m do not fit the table")
    return check_scene(Scene(table=table, block_size=block_size, objects=tuple(placed)))


def add_obstacles(
    scene: Scene,
    rng: np.random.Generator,
    a: str,
    b: str,
    k: int,
    *,
    spread: float | None = None,
    min_gap: float | None = None,
    max_tries: int = 2000,
) -> Scene:
    """The scene with k extra blocks placed between or near blocks a and b.

    Each obstacle's centre is drawn on the segment a-b (from 20% to 80% of the way) and moved
    sideways by up to `spread` metres (default 2 block sizes); it keeps `min_gap` (default half a
    block size) from every block. Colours are the palette colours not yet used, ids = colour names.
    """
    block_a, block_b = scene.get(a), scene.get(b)
    size = scene.block_size
    spread = 2 * size if spread is None else spread
    min_gap = size / 2 if min_gap is None else min_gap
    used = {obj.colour for obj in scene.objects} | set(scene.ids)
    free = [c for c in PALETTE if c not in used]
    if k < 0 or k > len(free):
        raise SceneError(f"k must be in [0, {len(free)}] (the palette colours still free), got {k}")
    pa, pb = np.array(block_a.position), np.array(block_b.position)
    direction = pb - pa
    length = float(np.linalg.norm(direction))
    normal = np.array([-direction[1], direction[0]]) / length if length > 0 else np.array([0.0, 1.0])
    placed = list(scene.objects)
    for colour in free[:k]:
        for _ in range(max_tries):
            centre = pa + rng.uniform(0.2, 0.8) * direction + rng.uniform(-spread, spread) * normal
            candidate = Block(id=colour, colour=colour, size=size, position=(float(centre[0]), float(centre[1])))
            if _fits(candidate, placed, scene.table, min_gap, 0.0):
                placed.append(candidate)
                break
        else:
            raise SceneError(f"could not place obstacle {colour!r} between {a!r} and {b!r} after {max_tries} tries")
    return check_scene(scene.with_objects(placed))


def task_scene(
    rng: np.random.Generator,
    *,
    n_others: int | None = None,
    table_size: tuple[float, float] = (1.2, 0.9),
    block_size: float = 0.05,
    margin: float | None = None,
    landmark_room: float = 2.5,
    max_tries: int = 2000,
) -> tuple[Scene, str, str]:
    """A scene for a two-block action, drawn from the whole range a person may set up.

    Returns (scene, theme id, landmark id). Every block has a random yaw (a square's
    orientation is a quarter turn, so [-pi/4, pi/4) is every orientation). The landmark
    stands anywhere on the table at least `landmark_room` blocks from its edges (so that there
    is room to go round it: a block at the edge cannot be circled by a block that slides on the
    table); the theme at a centre distance drawn uniformly from
    touching (one block) to the farthest the table allows from the landmark, at a random
    bearing; `n_others` other blocks (default: 0 to 3 at random), each either in the way
    (on or beside the segment between the two, or right beside the landmark) or anywhere
    on the table, a tenth of a block from every other block at least.
    """
    table = Table(size=table_size)
    margin = block_size / 2 if margin is None else margin
    hx, hy = table.half
    k = int(rng.integers(0, 4)) if n_others is None else int(n_others)
    colours = [list(PALETTE)[i] for i in rng.permutation(len(PALETTE))]
    if k + 2 > len(colours):
        raise SceneError(f"n_others must be at most {len(colours) - 2}, got {k}")

    def yaw() -> float:
        return float(rng.uniform(-math.pi / 4, math.pi / 4))

    def fits(block: Block, placed: Sequence[Block], gap: float) -> bool:
        return _fits(block, placed, table, gap, margin)

    landmark = None
    room = landmark_room * block_size
    for _ in range(max_tries):
        cand = Block(colours[1], colours[1], block_size,
                     (float(rng.uniform(-hx + room, hx - room)), float(rng.uniform(-hy + room, hy - room))), yaw())
        if fits(cand, [], 0.0):
            landmark = cand
            break
    if landmark is None:
        raise SceneError(f"a block of {block_size} m does not fit the table {table_size}")
    lx, ly = landmark.position
    far = max(math.hypot(cx - lx, cy - ly) for cx in (-hx, hx) for cy in (-hy, hy)) - margin - block_size
    theme = None
    for _ in range(max_tries):
        d = float(rng.uniform(block_size, max(far, block_size)))
        for _ in range(50):
            h = float(rng.uniform(-math.pi, math.pi))
            cand = Block(colours[0], colours[0], block_size, (lx + d * math.cos(h), ly + d * math.sin(h)), yaw())
            if fits(cand, [landmark], block_size / 50):
                theme = cand
                break
        if theme is not None:
            break
    if theme is None:
        raise SceneError("could not place the theme block beside the landmark")
    placed = [theme, landmark]
    pa, pb = np.array(theme.position), np.array(landmark.position)
    direction = pb - pa
    normal = np.array([-direction[1], direction[0]]) / max(float(np.linalg.norm(direction)), 1e-9)
    for colour in colours[2: 2 + k]:
        for _ in range(max_tries):
            where = rng.uniform()
            if where < 0.35:  # in the way, between the two
                centre = pa + rng.uniform(0.1, 0.9) * direction + rng.uniform(-1.5, 1.5) * block_size * normal
            elif where < 0.6:  # right beside the landmark
                h = rng.uniform(-math.pi, math.pi)
                centre = pb + rng.uniform(1.0, 2.5) * block_size * np.array([math.cos(h), math.sin(h)])
            else:  # anywhere
                centre = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy)])
            cand = Block(colour, colour, block_size, (float(centre[0]), float(centre[1])), yaw())
            if fits(cand, placed, block_size / 10):
                placed.append(cand)
                break
        else:
            raise SceneError(f"could not place block {colour!r} after {max_tries} tries")
    return check_scene(Scene(table=table, block_size=block_size, objects=tuple(placed))), theme.id, landmark.id
