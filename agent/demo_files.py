"""Loading demonstrations from files: trajectory CSV, the real-demos CSV, or demo JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agent import realdata
from agent.core.concepts import Demonstration, DemoError


def load_demos(spec: str, binding: dict[str, str] | None = None, block_size: float | None = None,
               fps: float = 30.0) -> list[Demonstration]:
    """Demonstrations named by `spec`:

    - `FILE.csv` with columns frame,object,x,y[,z][,yaw] (one demonstration; `binding` names the roles),
    - `slide_demos_dev.csv#SlideAround:Session1:0` (the real-demos format, a selector
      of action[:session[:index]]; theme = mover, landmark = the other block),
    - `FILE.json`, a Demonstration document (agent.core.concepts.Demonstration.to_json).
    """
    path_s, _, selector = spec.partition("#")
    path = Path(path_s)
    if not path.exists():
        raise DemoError(f"{path}: no such file")
    if path.suffix == ".json":
        try:
            doc = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise DemoError(f"{path}:{err.lineno}: not JSON: {err.msg}") from None
        except UnicodeDecodeError:
            raise DemoError(f"{path}: not UTF-8 text; a demonstration is a JSON or CSV file") from None
        docs = doc if isinstance(doc, list) else [doc]
        try:
            demos = [Demonstration.from_json(d) for d in docs]
        except DemoError as err:
            raise DemoError(f"{path}: {err}") from None
        if binding:
            demos = [_rebind(d, binding) for d in demos]
        return demos
    try:
        real = realdata.is_real_format(path)
    except UnicodeDecodeError:
        raise DemoError(f"{path}: not UTF-8 text; a demonstration is a JSON or CSV file") from None
    if real:
        found = realdata.load(path)
        if selector:
            found = realdata.select(found, selector)
        # each recording binds theme (the mover) and landmark itself; roles given must agree
        return [_rebind(r.demo, binding) if binding else r.demo for r in found]
    if selector:
        raise DemoError(f"{path}: a selector (#...) only applies to the real-demos format")
    from agent.trajectory_io import TrajectoryError, read_trajectory_csv_all

    try:
        frames, objects, pos, z, yaw = read_trajectory_csv_all(path)
    except TrajectoryError as err:
        raise DemoError(str(err)) from None
    t = (np.asarray(frames, dtype=float) - float(frames[0])) / fps
    try:
        demo = Demonstration(t=t, pos=pos, objects=tuple(objects), binding={},
                             block_size=block_size or 0.05, source=str(path), z=z, yaw=yaw)
    except DemoError as err:
        raise DemoError(f"{path}: {err}") from None
    return [_rebind(demo, binding or {})]


def _rebind(demo: Demonstration, binding: dict[str, str]) -> Demonstration:
    merged = {**demo.binding, **binding}
    return demo.with_binding(merged)
