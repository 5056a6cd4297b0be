"""Reading the real demonstrations of data/real_demos (Kinect-tracked blocks; ../shared/data/real_demos shipped with the repository)."""

from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agent.core.concepts import Demonstration, DemoError

REAL_BLOCK_SIZE = 0.15
"""The real blocks are squares of 0.15 m (the data's README)."""

COLUMNS = ("action", "session", "demo", "frame", "t", "mover", "landmark",
           "mover_x", "mover_y", "mover_rot", "landmark_x", "landmark_y", "landmark_rot")
"""The columns of the development set, in its order."""

ROT_COLUMNS = ("mover_rot", "landmark_rot")
"""Optional: a file of this format without them shows no orientations (Demonstration.yaw None),
and the learner asks nothing about turning or lining up from it."""

REQUIRED = tuple(c for c in COLUMNS if c not in ROT_COLUMNS)

FPS = 30.0


DEMOS_ENV = "SHOWME_REAL_DEMOS"
"""An environment variable naming another folder of the real demonstrations (or the CSV itself)."""

SHIPPED = Path(__file__).resolve().parent.parent / "data" / "real_demos" / "slide_demos_dev.csv"
"""The development set as the repository ships it (a copy of ../shared/data/real_demos, MIT, with its LICENSE)."""


def default_path() -> Path:
    """The development set: $SHOWME_REAL_DEMOS when set, else the repository's data/real_demos."""
    given = os.environ.get(DEMOS_ENV)
    if not given:
        if SHIPPED.exists():
            return SHIPPED
        raise FileNotFoundError(f"{SHIPPED.relative_to(SHIPPED.parents[2])} is missing from the checkout; "
                                f"set ${DEMOS_ENV} to the folder of slide_demos_dev.csv")
    p = Path(given).expanduser()
    p = p / "slide_demos_dev.csv" if p.is_dir() else p
    if not p.exists():
        raise FileNotFoundError(f"${DEMOS_ENV} names {given}, which has no slide_demos_dev.csv")
    return p


def object_id(name: str) -> str:
    """A bus-safe id for a block name: 'Stella Artois' -> 'stella_artois'."""
    return re.sub(r"[^a-z0-9_-]+", "_", name.strip().lower()).strip("_") or "block"


@dataclass(frozen=True, slots=True)
class RealDemo:
    """One recorded demonstration with its action label."""

    action: str
    session: str
    index: str
    demo: Demonstration

    @property
    def selector(self) -> str:
        return f"{self.action}:{self.session}:{self.index}"


def is_real_format(path: str | Path) -> bool:
    """Whether the file's header is the development set's (COLUMNS, the rotations optional)."""
    with open(path, newline="") as f:
        header = next(csv.reader(f), [])
    names = tuple(h.strip() for h in header if h.strip() not in ROT_COLUMNS)
    return names[: len(REQUIRED)] == REQUIRED


def load(path: str | Path | None = None) -> list[RealDemo]:
    """Every demonstration in the file, theme = the mover, landmark = the other block."""
    path = Path(path) if path else default_path()
    groups: dict[tuple[str, str, str], list[tuple[int, dict[str, str]]]] = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        header = [h.strip() for h in reader.fieldnames or ()]
        missing = [c for c in REQUIRED if c not in header]
        if missing:
            raise DemoError(f"{path}: missing columns {', '.join(missing)}")
        rot = [c for c in ROT_COLUMNS if c in header]
        if len(rot) == 1:
            raise DemoError(f"{path}: {rot[0]} without {next(c for c in ROT_COLUMNS if c not in rot)}: "
                            "give both rotations or neither")
        for line, row in enumerate(reader, start=2):
            groups.setdefault((row["action"], row["session"], row["demo"]), []).append((line, row))
    out = []
    for (action, session, index), rows in groups.items():
        try:
            t = np.array([float(r["t"]) for _, r in rows]) / FPS
            pos = np.array([[[float(r["mover_x"]), float(r["mover_y"])],
                             [float(r["landmark_x"]), float(r["landmark_y"])]] for _, r in rows])
            yaw = np.array([[float(r["mover_rot"]), float(r["landmark_rot"])] for _, r in rows]) if rot else None
        except ValueError as err:
            raise DemoError(f"{path}:{rows[0][0]}: non-numeric value in {action}:{session}:{index}: {err}") from None
        mover, landmark = object_id(rows[0][1]["mover"]), object_id(rows[0][1]["landmark"])
        demo = Demonstration(t=t, pos=pos, objects=(mover, landmark), yaw=yaw,
                             binding={"theme": mover, "landmark": landmark},
                             block_size=REAL_BLOCK_SIZE, source=f"{path.name}#{action}:{session}:{index}")
        out.append(RealDemo(action, session, index, demo))
    return out


def select(demos: list[RealDemo], selector: str) -> list[RealDemo]:
    """Demos matching 'Action', 'Action:Session' or 'Action:Session:index'."""
    parts = selector.split(":")
    found = [d for d in demos if [d.action, d.session, d.index][: len(parts)] == parts]
    if not found:
        known = sorted({d.action for d in demos})
        raise DemoError(f"no demonstration matches {selector!r}; actions: {', '.join(known)}")
    return found
