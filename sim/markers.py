"""Fiducial markers for the camera tracker (docs/tracker.md): which ArUco marker is on which block,
where the table markers lie, and printable sheets of both.

Two small JSON documents, each checked on load with errors that name the field:

- the blocks file (`BlockMarkers`): the ArUco dictionary, and for each block its marker id,
  object id, colour and size; a marker is stuck centred on the block's top face;
- the table layout (`TableMarkers`): markers lying flat on the table at known spots (the
  corners of a measured rectangle, say), from which calibration finds the table plane.

`marker_sheet` draws them at their true printed size (PNG pages at a given dpi, or one PDF).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from sim.scene import ID_PATTERN, MAX_BLOCK_SIZE, MIN_BLOCK_SIZE, PALETTE, SceneError, colour_rgb

MARKERS_SCHEMA = 1
"""Version of the blocks and table-layout documents."""

DICTIONARIES: Mapping[str, int] = {
    name[len("DICT_"):].lower(): getattr(cv2.aruco, name)
    for name in dir(cv2.aruco) if name.startswith("DICT_") and name == name.upper()
}
"""ArUco dictionaries by short name ('4x4_50', 'apriltag_36h11', ...)."""

DEFAULT_DICTIONARY = "4x4_50"
"""Few, large cells: readable on a small marker seen from afar and a little blurred."""

DEFAULT_MARKER_FRACTION = 0.8
"""A block's marker is this fraction of its top face (the rest is a white quiet zone)."""

TABLE_MARKER_SIZE = 0.08
"""Edge of the table markers' black square, metres."""


class MarkerError(ValueError):
    """A blocks file or table layout that cannot be used, with the field and the reason."""


def dictionary_name(name: str) -> str:
    """The short name of an ArUco dictionary ('DICT_4X4_50' and '4x4_50' -> '4x4_50')."""
    key = str(name).strip().lower()
    key = key[len("dict_"):] if key.startswith("dict_") else key
    if key not in DICTIONARIES:
        raise MarkerError(f"unknown ArUco dictionary {name!r}; known: {', '.join(sorted(DICTIONARIES))}")
    return key


def dictionary(name: str) -> cv2.aruco.Dictionary:
    """The OpenCV ArUco dictionary of that name."""
    return cv2.aruco.getPredefinedDictionary(DICTIONARIES[dictionary_name(name)])


def dictionary_size(name: str) -> int:
    """How many markers the dictionary has (ids 0 .. size - 1)."""
    return int(dictionary(name).bytesList.shape[0])


def _number(doc: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MarkerError(f"{where}{key} must be a number, got {value!r}")
    return float(value)


def _marker_id(value: Any, where: str, n_markers: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < n_markers:
        raise MarkerError(f"{where}marker must be an integer from 0 to {n_markers - 1} (the dictionary's ids), "
                          f"got {value!r}")
    return value


def _unknown(doc: Mapping[str, Any], known: set[str], where: str) -> None:
    extra = sorted(set(doc) - known)
    if extra:
        raise MarkerError(f"{where}{extra[0]}: unknown field; fields: {', '.join(sorted(known))}")


def read_json(path: str | Path, error: type[ValueError] = MarkerError) -> Any:
    """The JSON document of a file; `error` (the caller's error type) saying why not."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"{path}: cannot read: {err.strerror}") from None
    except (ValueError, UnicodeDecodeError) as err:
        raise error(f"{path}: not JSON: {err}") from None


def _entries(doc: Mapping[str, Any], key: str, fields: set[str], required: Sequence[str],
             where: str) -> list[tuple[str, dict[str, Any]]]:
    """The objects of the list doc[key], each with its place ('blocks[2].'), checked for
    unknown and missing fields."""
    shape = "{" + ", ".join(required) + "}"
    raw = doc.get(key)
    if not isinstance(raw, list):
        raise MarkerError(f"{where}{key} must be a list of {shape}, got {raw!r}")
    out = []
    for i, entry in enumerate(raw):
        at = f"{where}{key}[{i}]."
        if not isinstance(entry, dict):
            raise MarkerError(f"{at[:-1]} must be an object {shape}, got {entry!r}")
        _unknown(entry, fields, at)
        for name in required:
            if name not in entry:
                raise MarkerError(f"{at}{name} is missing")
        out.append((at, entry))
    return out


# --- the blocks ---------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class MarkedBlock:
    """One block with a marker centred on its top face."""

    marker: int
    """ArUco marker id."""
    id: str
    """Object id published on scene/poses ([a-z0-9_-]+)."""
    colour: str
    """Palette name or '#rrggbb'."""
    size: float
    """Cube edge, metres: the marker lies this high above the table."""
    marker_size: float
    """Edge of the marker's black square as printed, metres."""


@dataclass(frozen=True, slots=True)
class BlockMarkers:
    """The blocks file: marker id -> block (docs/tracker.md, "The blocks file")."""

    dictionary: str
    """Short name of the ArUco dictionary (DICTIONARIES)."""
    blocks: tuple[MarkedBlock, ...]
    """The blocks, in the order they are published."""
    by_marker: dict[int, MarkedBlock] = field(init=False, repr=False, compare=False)
    """The same blocks by marker id."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "dictionary", dictionary_name(self.dictionary))
        n = dictionary_size(self.dictionary)
        if not self.blocks:
            raise MarkerError("blocks: at least one block is needed")
        seen_ids: set[str] = set()
        by_marker: dict[int, MarkedBlock] = {}
        for i, b in enumerate(self.blocks):
            where = f"blocks[{i}]."
            _marker_id(b.marker, where, n)
            if b.marker in by_marker:
                raise MarkerError(f"{where}marker {b.marker} is also on {by_marker[b.marker].id!r}")
            if not isinstance(b.id, str) or not ID_PATTERN.fullmatch(b.id):
                raise MarkerError(f"{where}id must be lower-case letters, digits, '_' or '-', got {b.id!r}")
            if b.id in seen_ids:
                raise MarkerError(f"{where}id {b.id!r} is used twice")
            try:
                colour_rgb(b.colour)
            except SceneError as err:
                raise MarkerError(f"{where}{err}") from None
            if not MIN_BLOCK_SIZE <= b.size <= MAX_BLOCK_SIZE:
                raise MarkerError(f"{where}size must be in [{MIN_BLOCK_SIZE}, {MAX_BLOCK_SIZE}] m, got {b.size}")
            if not 0 < b.marker_size <= b.size:
                raise MarkerError(f"{where}marker_size must be > 0 and at most the block's size ({b.size} m), "
                                  f"got {b.marker_size}")
            seen_ids.add(b.id)
            by_marker[b.marker] = b
        object.__setattr__(self, "by_marker", by_marker)

    @classmethod
    def of(cls, names: Sequence[str], *, size: float = 0.05, marker_size: float | None = None,
           dictionary: str = DEFAULT_DICTIONARY, first_marker: int = 0) -> "BlockMarkers":
        """Blocks named `names` ('red', or 'id:colour' for an id that is not a colour), markers
        first_marker, first_marker + 1, ... in that order."""
        marker_size = round(size * DEFAULT_MARKER_FRACTION, 4) if marker_size is None else marker_size
        blocks = []
        for i, name in enumerate(names):
            obj, _, colour = str(name).partition(":")
            if not colour:
                if obj not in PALETTE:
                    raise MarkerError(f"{name!r}: say its colour, as {obj}:red (colours: {', '.join(PALETTE)})")
                colour = obj
            blocks.append(MarkedBlock(marker=first_marker + i, id=obj, colour=colour, size=float(size),
                                      marker_size=float(marker_size)))
        return cls(dictionary=dictionary, blocks=tuple(blocks))

    @classmethod
    def from_json(cls, doc: Any, where: str = "") -> "BlockMarkers":
        if not isinstance(doc, dict):
            raise MarkerError(f"{where}a blocks file is a JSON object with 'blocks', got {type(doc).__name__}")
        _unknown(doc, {"schema", "dictionary", "block_size", "marker_size", "blocks"}, where)
        if doc.get("schema", MARKERS_SCHEMA) != MARKERS_SCHEMA:
            raise MarkerError(f"{where}schema {doc.get('schema')!r} is not supported (this version reads {MARKERS_SCHEMA})")
        size = _number(doc, "block_size", where, 0.05)
        marker_size = _number(doc, "marker_size", where, round(size * DEFAULT_MARKER_FRACTION, 4))
        blocks = []
        for at, b in _entries(doc, "blocks", {"marker", "id", "colour", "size", "marker_size"}, ("marker", "id"), where):
            obj = b["id"]
            colour = b.get("colour", obj if obj in PALETTE else None)
            if colour is None:
                raise MarkerError(f"{at}colour is missing (and {obj!r} is not a colour name)")
            blocks.append(MarkedBlock(marker=b["marker"], id=obj, colour=colour, size=_number(b, "size", at, size),
                                      marker_size=_number(b, "marker_size", at, marker_size)))
        return cls(dictionary=str(doc.get("dictionary", DEFAULT_DICTIONARY)), blocks=tuple(blocks))

    def to_json(self) -> dict[str, Any]:
        return {"schema": MARKERS_SCHEMA, "dictionary": self.dictionary,
                "blocks": [{"marker": b.marker, "id": b.id, "colour": b.colour, "size": b.size,
                            "marker_size": b.marker_size} for b in self.blocks]}

    @classmethod
    def load(cls, path: str | Path) -> "BlockMarkers":
        return cls.from_json(read_json(path), f"{Path(path).name}: ")

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=2) + "\n", encoding="utf-8")


# --- the table layout ---------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class TableMarker:
    """One marker lying flat on the table at a known spot."""

    marker: int
    """ArUco marker id."""
    x: float
    """Centre, metres east of the table origin."""
    y: float
    """Centre, metres north of the table origin."""
    size: float
    """Edge of the black square as printed, metres."""
    yaw: float = 0.0
    """Radians counter-clockwise from 'the marker's top edge faces north'."""

    def corners(self) -> np.ndarray:
        """The four corners in the table frame, in ArUco's order (top-left, top-right,
        bottom-right, bottom-left of the printed marker), shape (4, 2), metres."""
        h = self.size / 2
        local = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return local @ np.array([[c, s], [-s, c]]) + (self.x, self.y)


@dataclass(frozen=True, slots=True)
class TableMarkers:
    """The table layout: markers at known spots (docs/tracker.md, "Calibrating")."""

    dictionary: str
    """Short name of the ArUco dictionary."""
    markers: tuple[TableMarker, ...]
    """At least two; four at the corners of a rectangle is the usual layout."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "dictionary", dictionary_name(self.dictionary))
        n = dictionary_size(self.dictionary)
        if len(self.markers) < 2:
            raise MarkerError(f"a table layout needs at least 2 markers (4 is better), got {len(self.markers)}")
        seen: set[int] = set()
        for i, m in enumerate(self.markers):
            _marker_id(m.marker, f"markers[{i}].", n)
            if m.marker in seen:
                raise MarkerError(f"markers[{i}].marker {m.marker} is listed twice")
            if not m.size > 0:
                raise MarkerError(f"markers[{i}].size must be > 0, got {m.size}")
            seen.add(m.marker)

    @classmethod
    def rectangle(cls, width: float, depth: float, *, size: float = TABLE_MARKER_SIZE,
                  dictionary: str = DEFAULT_DICTIONARY, first_marker: int | None = None) -> "TableMarkers":
        """Four markers centred on the corners of a width x depth rectangle (metres, east-west x
        north-south) around the table origin: south-west, south-east, north-east, north-west,
        with the dictionary's last four ids unless first_marker says otherwise."""
        if not (width > size and depth > size):
            raise MarkerError(f"the rectangle ({width} x {depth} m) must be larger than a marker ({size} m)")
        first = dictionary_size(dictionary) - 4 if first_marker is None else first_marker
        spots = [(-width / 2, -depth / 2), (width / 2, -depth / 2), (width / 2, depth / 2), (-width / 2, depth / 2)]
        return cls(dictionary=dictionary, markers=tuple(TableMarker(marker=first + i, x=x, y=y, size=size)
                                                       for i, (x, y) in enumerate(spots)))

    @property
    def by_marker(self) -> dict[int, TableMarker]:
        return {m.marker: m for m in self.markers}

    @classmethod
    def from_json(cls, doc: Any, where: str = "") -> "TableMarkers":
        if not isinstance(doc, dict):
            raise MarkerError(f"{where}a table layout is a JSON object with 'markers', got {type(doc).__name__}")
        _unknown(doc, {"schema", "dictionary", "marker_size", "markers"}, where)
        size = _number(doc, "marker_size", where, TABLE_MARKER_SIZE)
        markers = []
        for at, m in _entries(doc, "markers", {"marker", "x", "y", "size", "yaw"}, ("marker", "x", "y"), where):
            markers.append(TableMarker(marker=m["marker"], x=_number(m, "x", at), y=_number(m, "y", at),
                                       size=_number(m, "size", at, size), yaw=_number(m, "yaw", at, 0.0)))
        return cls(dictionary=str(doc.get("dictionary", DEFAULT_DICTIONARY)), markers=tuple(markers))

    def to_json(self) -> dict[str, Any]:
        return {"schema": MARKERS_SCHEMA, "dictionary": self.dictionary,
                "markers": [{"marker": m.marker, "x": m.x, "y": m.y, "size": m.size, "yaw": m.yaw}
                            for m in self.markers]}

    @classmethod
    def load(cls, path: str | Path) -> "TableMarkers":
        return cls.from_json(read_json(path), f"{Path(path).name}: ")


# --- images of markers ----------------------------------------------------------------------------

def marker_image(dictionary_name_: str, marker: int, pixels: int) -> np.ndarray:
    """The marker's black square with its bits, `pixels` wide, uint8 (0 black, 255 white)."""
    return cv2.aruco.generateImageMarker(dictionary(dictionary_name_), int(marker), int(pixels), borderBits=1)


def face_texture(dictionary_name_: str, marker: int, marker_fraction: float, pixels: int = 256) -> np.ndarray:
    """A block's top face as printed: the marker centred on white, `pixels` square, uint8."""
    face = np.full((pixels, pixels), 255, dtype=np.uint8)
    side = int(round(pixels * marker_fraction))
    off = (pixels - side) // 2
    face[off:off + side, off:off + side] = marker_image(dictionary_name_, marker, side)
    return face


@dataclass(frozen=True, slots=True)
class SheetItem:
    """One thing on a printed sheet: a marker, the square to cut it to, and a label."""

    dictionary: str
    marker: int
    marker_size: float
    """Black square, metres."""
    cut_size: float
    """The square to cut out (a block's face; the marker plus a quiet zone for a table marker), metres."""
    label: str
    north: bool = False
    """Draw an arrow: this edge faces north (table markers)."""


def sheet_items(blocks: BlockMarkers | None = None, table: TableMarkers | None = None) -> list[SheetItem]:
    """What `showme tracker markers` prints: each block's top face, then each table marker."""
    items = []
    for b in (blocks.blocks if blocks else ()):
        name = f"{b.id} block" if b.id == b.colour else f"{b.id} block ({b.colour})"
        items.append(SheetItem(blocks.dictionary, b.marker, b.marker_size, b.size,
                               f"{name}, marker {b.marker}, {b.marker_size * 1000:.0f} mm"))
    compass = {(-1, -1): "south-west", (1, -1): "south-east", (1, 1): "north-east", (-1, 1): "north-west"}
    for m in (table.markers if table else ()):
        corner = compass.get((int(np.sign(m.x)), int(np.sign(m.y))), "")
        items.append(SheetItem(table.dictionary, m.marker, m.size, m.size * 1.25,
                               f"table {corner} marker {m.marker}: centre at x {m.x:+.3f} m, y {m.y:+.3f} m",
                               north=True))
    return items


A4_M = (0.210, 0.297)
"""An A4 page, metres."""


def marker_sheet(items: Sequence[SheetItem], *, dpi: int = 300, page: tuple[float, float] = A4_M,
                 margin: float = 0.012) -> list[np.ndarray]:
    """Pages (H, W) uint8 grey images at `dpi` with every item at its true size: the marker, a
    thin grey square to cut along, the label under it, and a 100 mm scale bar to check the
    printer did not scale the page (print at 100%, "actual size")."""
    from PIL import Image, ImageDraw, ImageFont

    if not items:
        raise MarkerError("nothing to print: give a blocks file, a table layout or both")
    px_m = dpi / 0.0254
    width, height = (int(round(v * px_m)) for v in page)
    gap = int(round(0.006 * px_m))
    font_px = max(10, int(round(0.0032 * px_m)))
    try:
        font = ImageFont.load_default(size=font_px)
    except TypeError:  # Pillow < 10.1 has one bitmap size
        font = ImageFont.load_default()
    m_px = int(round(margin * px_m))
    label_h = int(font_px * 1.6)
    pages: list[Image.Image] = []
    img = draw = None
    x = y = row_h = 0

    def new_page() -> None:
        nonlocal img, draw, x, y, row_h
        img = Image.new("L", (width, height), 255)
        draw = ImageDraw.Draw(img)
        bar = int(round(0.1 * px_m))
        by = height - m_px - label_h
        draw.rectangle([m_px, by, m_px + bar, by + max(3, font_px // 3)], fill=0)
        draw.text((m_px, by + font_px // 2), "this bar is 100 mm: print at actual size (100%)", fill=0, font=font)
        pages.append(img)
        x, y, row_h = m_px, m_px, 0

    new_page()
    for item in items:
        cut = int(round(item.cut_size * px_m))
        side = int(round(item.marker_size * px_m))
        text = item.label
        text_w = int(draw.textlength(text, font=font))
        cell_w, cell_h = max(cut, text_w), cut + label_h + (label_h if item.north else 0)
        if cell_w > width - 2 * m_px or cell_h > height - 3 * m_px - label_h:
            raise MarkerError(f"marker {item.marker} ({item.cut_size * 1000:.0f} mm) does not fit on the page")
        if x + cell_w > width - m_px:
            x, y, row_h = m_px, y + row_h + gap, 0
        if y + cell_h > height - 2 * m_px - label_h:
            new_page()
        top = y + (label_h if item.north else 0)
        if item.north:
            cx = x + cut // 2
            draw.line([cx, y + label_h - 2, cx, y + 2], fill=0, width=max(2, font_px // 6))
            draw.polygon([(cx, y), (cx - font_px // 3, y + font_px // 2), (cx + font_px // 3, y + font_px // 2)], fill=0)
            draw.text((cx + font_px // 2, y), "north", fill=0, font=font)
        draw.rectangle([x, top, x + cut - 1, top + cut - 1], outline=170, width=max(1, dpi // 150))
        off = (cut - side) // 2
        img.paste(Image.fromarray(marker_image(item.dictionary, item.marker, side)), (x + off, top + off))
        draw.text((x, top + cut + font_px // 4), text, fill=0, font=font)
        x += cell_w + gap
        row_h = max(row_h, cell_h)
    return [np.asarray(p) for p in pages]


def save_sheet(pages: Sequence[np.ndarray], path: str | Path, *, dpi: int = 300) -> list[Path]:
    """Write the pages: one PDF (every page, at its true size), or PNG files (path, then
    path-2.png, ... for more pages) carrying their dpi. Returns the files written."""
    from PIL import Image

    path = Path(path)
    images = [Image.fromarray(p) for p in pages]
    suffix = path.suffix.lower()
    try:
        if suffix == ".pdf":
            images[0].save(path, save_all=True, append_images=images[1:], resolution=float(dpi))
            return [path]
        if suffix != ".png":
            raise MarkerError(f"{path}: write a .pdf or a .png")
        out = [path] + [path.with_name(f"{path.stem}-{i}{path.suffix}") for i in range(2, len(images) + 1)]
        for img, p in zip(images, out):
            img.save(p, dpi=(dpi, dpi))
        return out
    except OSError as err:
        raise MarkerError(f"{path}: cannot write: {err.strerror or err}") from None
