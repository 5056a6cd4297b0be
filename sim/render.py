"""Pictures of trajectories: a top-down PNG with an optional QSR timeline, and a GIF of the pybullet scene.

matplotlib runs on its Agg backend (no display). The GIF frames come from pybullet's
ER_TINY_RENDERER, which works in DIRECT mode.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.patheffects as path_effects  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch, Polygon, Rectangle  # noqa: E402

from agent.core.concepts import Demonstration  # noqa: E402
from sim.scene import PALETTE, Block, Scene, Table, block_corners, colour_rgb  # noqa: E402

_LOGGER = logging.getLogger(__name__)

STATIC_M = 0.002
"""A block whose path is shorter than this is drawn as static."""
STATIC_BLOCKS = 0.2
"""A block that never strays farther than this many block sizes from where it started is
drawn as static too: a tracker's jitter on a block that stayed put adds up to centimetres of
"path" over a few seconds, which a picture must not show as a move."""

_FALLBACK_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")
_VALUE_COLOURS = ("#8dd3c7", "#fdb462", "#bebada", "#fb8072", "#80b1d3", "#b3de69", "#fccde5",
                  "#ffffb3", "#bc80bd", "#ccebc5", "#ffed6f", "#d9d9d9")
_UNDEFINED = {None, "", "undefined", "?"}


class RenderError(ValueError):
    """Input that cannot be drawn (bad CSV, mismatched shapes), with the place."""


@dataclass(frozen=True, slots=True, eq=False)
class _Track:
    t: np.ndarray
    pos: np.ndarray
    yaw: np.ndarray
    objects: tuple[str, ...]
    colours: tuple[str, ...]
    sizes: tuple[float, ...]
    table_size: tuple[float, float] | None


def guess_colour(obj_id: str, index: int = 0) -> str:
    """The palette colour an id names ('red', 'red_2', 'big-blue'), else a fallback colour by index."""
    for word in obj_id.replace("-", "_").split("_"):
        if word in PALETTE:
            return word
    return _FALLBACK_COLOURS[index % len(_FALLBACK_COLOURS)]


def _track(source: Any, table_size: tuple[float, float] | None) -> _Track:
    if isinstance(source, Demonstration):
        n_frames, n_objects = source.pos.shape[:2]
        yaw = source.yaw if source.yaw is not None else np.zeros((n_frames, n_objects))
        return _Track(source.t, source.pos, yaw, source.objects,
                      tuple(guess_colour(o, i) for i, o in enumerate(source.objects)),
                      (source.block_size,) * n_objects, table_size)
    if isinstance(source, Scene):  # the blocks as they stand: one frame
        blocks = source.objects
        return _Track(np.zeros(1), np.array([[b.position for b in blocks]], dtype=float).reshape(1, len(blocks), 2),
                      np.array([[b.yaw for b in blocks]], dtype=float).reshape(1, len(blocks)),
                      tuple(b.id for b in blocks), tuple(b.colour for b in blocks), tuple(b.size for b in blocks),
                      table_size or tuple(source.table.size))
    needed = ("t", "pos", "yaw", "objects", "colours", "sizes", "table_size")
    if all(hasattr(source, name) for name in needed):  # sim.executor.Execution
        return _Track(np.asarray(source.t), np.asarray(source.pos), np.asarray(source.yaw), tuple(source.objects),
                      tuple(source.colours), tuple(source.sizes), table_size or tuple(source.table_size))
    raise RenderError(f"cannot draw a {type(source).__name__}: give a Demonstration, an Execution or a Scene")


def _rgb(colour: str) -> tuple[float, float, float]:
    try:
        return colour_rgb(colour)
    except ValueError:
        return matplotlib.colors.to_rgb(colour)


def _outline_for(rgb: tuple[float, float, float]) -> str:
    # Light colours (white, yellow) need a dark rim to show on the table.
    return "#333333" if sum(rgb) / 3 > 0.7 else "black"


def _line_colour(rgb: tuple[float, float, float]) -> tuple[float, float, float]:
    """A thin line in a block's colour, darkened for light colours (a white line on the table is not seen)."""
    return tuple(0.55 * c for c in rgb) if sum(rgb) / 3 > 0.7 else rgb


def _square(ax, x: float, y: float, yaw: float, size: float, **kw) -> None:
    ax.add_patch(Polygon(block_corners(x, y, yaw, size), closed=True, **kw))


def _scale_bar(ax, xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
    span = xlim[1] - xlim[0]
    length = next(v for v in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0) if v >= span / 8)
    x0 = xlim[0] + 0.04 * span
    y0 = ylim[0] + 0.025 * (ylim[1] - ylim[0])
    ax.plot([x0, x0 + length], [y0, y0], color="black", lw=3, solid_capstyle="butt", zorder=6)
    label = f"{length * 100:g} cm" if length < 1 else f"{length:g} m"
    ax.text(x0 + length / 2, y0 + 0.015 * (ylim[1] - ylim[0]), label, ha="center", va="bottom", fontsize=8, zorder=6)


def has_moved(path: np.ndarray, size: float) -> bool:
    """Whether a block's path (frames x 2) is drawn as a move: long enough, and straying from
    where it started by more than a tracker's jitter."""
    if path.shape[0] < 2:
        return False
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    return length >= STATIC_M and float(np.max(np.linalg.norm(path - path[0], axis=1))) >= STATIC_BLOCKS * size


def _draw_setup(ax, setup: _Track) -> list:
    """The setup moves before the action (blocks put out of the way, the mover put where it begins):
    where each such block stood, dotted, and its way to where the action found it, thin and dashed;
    the legend handles for them. The action itself is drawn over them as usual."""
    handles = []
    for j, obj in enumerate(setup.objects):
        path = setup.pos[:, j, :]
        if path.shape[0] < 2 or not has_moved(path, setup.sizes[j]):
            continue
        rgb = _rgb(setup.colours[j])
        edge, line = _outline_for(rgb), _line_colour(rgb)
        _square(ax, path[0][0], path[0][1], setup.yaw[0, j], setup.sizes[j], facecolor="none", edgecolor=edge,
                lw=1.0, ls=":", zorder=1)
        ax.plot(path[:, 0], path[:, 1], color=line, lw=1.2, ls=(0, (4, 3)), zorder=1.5, alpha=0.8)
        handles.append(Line2D([], [], color=line, lw=1.2, ls=(0, (4, 3)),
                              label=f"{obj}: moved before the action"))
    if handles:
        handles.append(Patch(facecolor="none", edgecolor="black", ls=":", label="before the setup"))
    return handles


def _draw_table_view(ax, track: _Track, title: str | None, setup: _Track | None = None) -> None:
    pos = track.pos if setup is None else np.concatenate([setup.pos.reshape(-1, 2), track.pos.reshape(-1, 2)])
    if track.table_size is not None:
        hx, hy = track.table_size[0] / 2, track.table_size[1] / 2
        ax.add_patch(Rectangle((-hx, -hy), 2 * hx, 2 * hy, facecolor="#f3e7d3", edgecolor="#8b6b3d", lw=2, zorder=0))
        lo = np.array([-hx, -hy])
        hi = np.array([hx, hy])
    else:
        lo = np.full(2, np.inf)
        hi = np.full(2, -np.inf)
    if pos.size:
        reach = max(track.sizes) if track.sizes else 0.05
        lo = np.minimum(lo, pos.reshape(-1, 2).min(axis=0) - reach)
        hi = np.maximum(hi, pos.reshape(-1, 2).max(axis=0) + reach)
    if not np.all(np.isfinite(lo)):
        lo, hi = np.array([-0.6, -0.45]), np.array([0.6, 0.45])
    pad = 0.05 * float(max(hi - lo))
    xlim = (float(lo[0] - pad), float(hi[0] + pad))
    # The bottom margin holds the scale bar, clear of the table and the blocks.
    ylim = (float(lo[1] - 2.6 * pad), float(hi[1] + pad))
    pos = track.pos
    handles = []
    placed: list[tuple] = []  # the boxes of the names written so far
    for j, obj in enumerate(track.objects):
        rgb = _rgb(track.colours[j])
        edge = _outline_for(rgb)
        path = pos[:, j, :]
        if path.shape[0] == 0:
            continue
        length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) if path.shape[0] > 1 else 0.0
        size = track.sizes[j]
        start, end = path[0], path[-1]
        moved = has_moved(path, size)
        if moved:
            _square(ax, start[0], start[1], track.yaw[0, j], size, facecolor=(*rgb, 0.25), edgecolor=edge,
                    lw=1.2, ls="--", zorder=2)
            line, = ax.plot(path[:, 0], path[:, 1], color=rgb, lw=2.2, zorder=3,
                            path_effects=[path_effects.Stroke(linewidth=3.6, foreground=edge), path_effects.Normal()])
            _arrows(ax, path, rgb, edge)
            label = f"{obj} (path {length * 100:.0f} cm)"
        else:
            label = obj if path.shape[0] == 1 else f"{obj} (static)"  # one frame: a scene as it stands
        _square(ax, end[0], end[1], track.yaw[-1, j], size, facecolor=rgb, edgecolor=edge, lw=1.5, zorder=4)
        (lx, ly), ha, va = _label_place(end, size, [pos[-1, k, :] for k in range(pos.shape[1]) if k != j], placed)
        ax.text(lx, ly, obj, ha=ha, va=va, fontsize=8, zorder=7,
                path_effects=[path_effects.withStroke(linewidth=2.5, foreground="white")])
        handles.append(Line2D([], [], color=_line_colour(rgb) if moved else rgb, lw=2.5 if moved else 6, marker=None if moved else "s",
                              markersize=8, markeredgecolor=edge, ls="-" if moved else "none", label=label))
    if pos.shape[0] > 1:  # a scene as it stands has no start and end
        handles.append(Patch(facecolor="white", edgecolor="black", ls="--", label="start"))
        handles.append(Patch(facecolor="grey", edgecolor="black", label="end"))
    if setup is not None:
        handles += _draw_setup(ax, setup)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.grid(True, color="#dddddd", lw=0.6, zorder=-1)
    ax.set_axisbelow(True)
    _scale_bar(ax, xlim, ylim)
    if track.t.size > 1:
        ax.text(0.99, 0.01, f"{track.t.shape[0]} frames, {float(track.t[-1] - track.t[0]):.2f} s",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="#555555")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    if title:
        ax.set_title(title)


def _label_place(at: np.ndarray, size: float, others: list[np.ndarray], placed: list[tuple] | None = None
                 ) -> tuple[tuple[float, float], str, str]:
    """Where a block's name goes: above it, unless that covers another block (a block right next to
    it on its north side had the name written across it) or another name (two blocks side by side
    read 'greenblue'); then below, right or left, the first side that is free, else the side that
    covers least. Returns the anchor and its alignment; the name's box is added to `placed`."""
    w, h, gap = 1.6 * size, 0.55 * size, 0.75 * size  # a short name at the pictures' scale
    x, y = float(at[0]), float(at[1])
    sides = (((x, y + gap), "center", "bottom", (x - w / 2, y + gap, x + w / 2, y + gap + h)),
             ((x, y - gap), "center", "top", (x - w / 2, y - gap - h, x + w / 2, y - gap)),
             ((x + gap, y), "left", "center", (x + gap, y - h / 2, x + gap + w, y + h / 2)),
             ((x - gap, y), "right", "center", (x - gap - w, y - h / 2, x - gap, y + h / 2)))
    placed = [] if placed is None else placed
    half = 0.55 * size
    blocks = [(float(o[0]) - half, float(o[1]) - half, float(o[0]) + half, float(o[1]) + half)
              for o in others if np.all(np.isfinite(o[:2]))]

    def covers(box: tuple) -> int:
        return sum(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in blocks + placed)

    best = next((side for side in sides if not covers(side[3])), None) or min(sides, key=lambda side: covers(side[3]))
    anchor, ha, va, box = best
    placed.append(box)
    return anchor, ha, va


def _arrows(ax, path: np.ndarray, rgb, edge: str) -> None:
    """Arrow heads along a path at about 1/4, 1/2 and 3/4 of its length, pointing the way it went."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    for frac in (0.25, 0.5, 0.75):
        i = int(np.searchsorted(cum, frac * total))
        i = min(max(i, 1), len(path) - 1)
        j0 = i - 1
        while j0 > 0 and cum[i] - cum[j0] < total * 0.02:
            j0 -= 1
        a, b = path[j0], path[i]
        if np.linalg.norm(b - a) < 1e-9:
            continue
        ax.annotate("", xy=b, xytext=a, zorder=5,
                    arrowprops=dict(arrowstyle="-|>,head_length=0.8,head_width=0.45", color=rgb, ec=edge, lw=1.0,
                                    shrinkA=0, shrinkB=0, mutation_scale=14))


def _runs(values: Sequence[Any]) -> list[tuple[int, int, Any]]:
    runs: list[tuple[int, int, Any]] = []
    for i, v in enumerate(values):
        if runs and runs[-1][2] == v:
            runs[-1] = (runs[-1][0], i + 1, v)
        else:
            runs.append((i, i + 1, v))
    return runs


def _draw_timeline(ax, timeline: Mapping[str, Sequence[Any]], t: np.ndarray) -> None:
    names = list(timeline)
    value_colour: dict[Any, str] = {}
    for name in names:
        for v in timeline[name]:
            if v not in _UNDEFINED and v not in value_colour:
                value_colour[v] = _VALUE_COLOURS[len(value_colour) % len(_VALUE_COLOURS)]
    n = max((len(v) for v in timeline.values()), default=0)
    use_time = t.size and all(len(v) == t.size for v in timeline.values())
    if use_time:
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        edges = np.concatenate([t, [t[-1] + dt]])
    else:
        edges = np.arange(n + 1, dtype=float)
    width_total = float(edges[-1] - edges[0]) if n else 1.0
    for row, name in enumerate(names):
        y = len(names) - 1 - row
        for a, b, v in _runs(list(timeline[name])):
            x0, x1 = edges[a], edges[b]
            if v in _UNDEFINED:
                ax.broken_barh([(x0, x1 - x0)], (y - 0.4, 0.8), facecolors="white", edgecolors="#bbbbbb", hatch="///", lw=0.5)
                continue
            ax.broken_barh([(x0, x1 - x0)], (y - 0.4, 0.8), facecolors=value_colour[v], edgecolors="white", lw=0.8)
            if (x1 - x0) / width_total * 100 > 0.9 * len(str(v)) + 0.8:
                ax.text((x0 + x1) / 2, y, str(v), ha="center", va="center", fontsize=7, clip_on=True)
    ax.set_yticks(range(len(names)))
    ax.set_yticklabels(list(reversed(names)), fontsize=8)
    ax.set_ylim(-0.6, len(names) - 0.4)
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel("time (s)" if use_time else "frame")
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    ax.tick_params(axis="y", length=0)
    handles = [Patch(facecolor=c, edgecolor="none", label=str(v)) for v, c in value_colour.items()]
    if any(v in _UNDEFINED for values in timeline.values() for v in values):
        handles.append(Patch(facecolor="white", edgecolor="#bbbbbb", hatch="///", label="undefined"))
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False,
                  title="values", title_fontsize=7, ncol=1 + len(handles) // 12)


def render_png(
    path: str | Path,
    demo_or_execution: Any,
    *,
    title: str | None = None,
    timeline: Mapping[str, Sequence[Any]] | None = None,
    table_size: tuple[float, float] | None = None,
    size_px: tuple[int, int] = (1000, 700),
    dpi: int = 100,
    setup: Any = None,
) -> Path:
    """Draw a top-down picture of the table with each block's trajectory, and an optional timeline strip.

    Start squares are dashed, end squares filled, both to scale; arrows show the direction.
    `timeline` maps a row name (e.g. "qdc(red,green)") to one value per frame (or per frame
    index); runs of equal values become labelled segments. `setup` (an Execution, e.g.
    agent.perform's `PerformResult.setup`) draws the moves made before the action too: where each
    block stood, dotted, and its way to the action's start, thin and dashed. Returns the path written.
    """
    track = _track(demo_or_execution, table_size)
    setup_track = _track(setup, table_size) if setup is not None else None
    if timeline is not None and not isinstance(timeline, Mapping):
        raise RenderError("timeline must map a row name to a list of values")
    rows = len(timeline) if timeline else 0
    width_in, height_in = size_px[0] / dpi, size_px[1] / dpi
    fig = plt.figure(figsize=(width_in, height_in), dpi=dpi)
    try:
        if rows:
            strip = min(0.45, 0.06 + 0.045 * rows)
            ax = fig.add_axes((0.08, strip + 0.1, 0.64, 0.88 - strip - 0.1 + 0.02))
            tax = fig.add_axes((0.16, 0.07, 0.56, strip - 0.03))
            _draw_timeline(tax, timeline, track.t)
        else:
            ax = fig.add_axes((0.08, 0.09, 0.64, 0.84))
        _draw_table_view(ax, track, title, setup_track)
        path = Path(path)
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    _LOGGER.debug("wrote %s", path)
    return path


# --- GIF ------------------------------------------------------------------------------------

def _frame_times(t: np.ndarray, fps: float, max_frames: int) -> np.ndarray:
    """Indices into t of the frames to show at about `fps`, at most max_frames."""
    if t.size == 0:
        return np.zeros(0, dtype=int)
    wanted = np.arange(float(t[0]), float(t[-1]) + 1e-9, 1.0 / fps)
    if wanted.size > max_frames:
        wanted = np.linspace(float(t[0]), float(t[-1]), max_frames)
    idx = np.clip(np.searchsorted(t, wanted), 0, t.size - 1)
    if idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    return idx


def replay_frames(world, trajectory: Any, *, fps: float = 10.0, size: tuple[int, int] = (320, 240),
                  max_frames: int = 300) -> list[np.ndarray]:
    """Camera images of `world` posed as `trajectory` (Execution or Demonstration) at about fps.

    The blocks are teleported (no physics); their poses before the replay are put back after it.
    """
    track = _track(trajectory, None)
    missing = [o for o in track.objects if o not in world.objects]
    if missing:
        raise RenderError(f"the world has no block {', '.join(map(repr, missing))}; it has {', '.join(world.objects)}")
    before = world.poses()
    frames = []
    try:
        for i in _frame_times(track.t, fps, max_frames):
            for j, obj in enumerate(track.objects):
                world.place(obj, float(track.pos[i, j, 0]), float(track.pos[i, j, 1]), float(track.yaw[i, j]))
            frames.append(_stamp(world.camera_image(*size), f"t = {float(track.t[i] - track.t[0]):.1f} s"))
    finally:
        for obj, pose in before.items():
            world.place(obj, pose.position[0], pose.position[1], pose.yaw, z=pose.position[2])
    return frames


def _stamp(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    draw.rectangle((4, 4, 8 + 7 * len(text), 18), fill=(255, 255, 255))
    draw.text((6, 5), text, fill=(0, 0, 0))
    return np.asarray(img)


def render_gif(
    path: str | Path,
    world_or_frames: Any,
    *,
    trajectory: Any = None,
    fps: float = 10.0,
    size: tuple[int, int] = (320, 240),
    max_frames: int = 300,
) -> Path:
    """Write an animated GIF (looping) of the pybullet scene.

    world_or_frames is either a sim.world.World (with `trajectory`, an Execution or
    Demonstration, to replay; without it, one still of the current scene) or a sequence of RGB
    frames (height, width, 3) uint8, e.g. World.camera_image() collected during an execution.
    """
    from PIL import Image

    if hasattr(world_or_frames, "camera_image"):
        world = world_or_frames
        if trajectory is None:
            frames = [world.camera_image(*size)]
        else:
            frames = replay_frames(world, trajectory, fps=fps, size=size, max_frames=max_frames)
    else:
        frames = [np.asarray(f, dtype=np.uint8) for f in world_or_frames]
    if not frames:
        raise RenderError("no frames to write")
    for i, f in enumerate(frames):
        if f.ndim != 3 or f.shape[2] != 3:
            raise RenderError(f"frame {i} must have shape (height, width, 3), got {f.shape}")
    images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=128) for f in frames]
    path = Path(path)
    images[0].save(path, save_all=True, append_images=images[1:], duration=max(20, round(1000 / fps)), loop=0)
    _LOGGER.debug("wrote %s (%d frames)", path, len(images))
    return path


# --- scenes for recorded trajectories ---------------------------------------------------

def safe_id(name: str) -> str:
    """An object id matching sim.scene.ID_PATTERN made from any name ('Block 1' -> 'block_1')."""
    out = re.sub(r"[^a-z0-9_-]+", "_", name.strip().lower()).strip("_")
    return out or "block"


def scene_for(demo: Demonstration, *, table_size: tuple[float, float] | None = None) -> Scene:
    """A scene (not geometrically checked) with the demo's blocks at their first-frame poses.

    The table is table_size, else the default 1.2 x 0.9 m table grown to hold every position.
    """
    if table_size is None:
        reach = np.abs(demo.pos.reshape(-1, 2)).max(axis=0) + demo.block_size if demo.pos.size else np.zeros(2)
        table_size = (max(1.2, float(2 * reach[0])), max(0.9, float(2 * reach[1])))
    blocks = []
    for j, obj in enumerate(demo.objects):
        obj_id = safe_id(obj)
        yaw = float(demo.yaw[0, j]) if demo.yaw is not None else 0.0
        blocks.append(Block(id=obj_id, colour=guess_colour(obj, j), size=demo.block_size,
                            position=(float(demo.pos[0, j, 0]), float(demo.pos[0, j, 1])), yaw=yaw))
    return Scene(table=Table(size=table_size), block_size=demo.block_size, objects=tuple(blocks))
