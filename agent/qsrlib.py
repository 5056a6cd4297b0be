"""QSRLib's request/response API over showme's vectorised features (docs/qsrlib.md): a QSRLib script
switches by changing its imports.

    # from qsrlib.qsrlib import QSRlib, QSRlib_Request_Message
    # from qsrlib_io.world_trace import Object_State, World_Trace
    from agent.qsrlib import QSRlib, QSRlib_Request_Message, Object_State, World_Trace

    world = World_Trace()
    world.add_object_state_series([Object_State(name="o1", timestamp=t, x=float(t), y=1.0) for t in range(3)])
    world.add_object_state_series([Object_State(name="o2", timestamp=t, x=0.0, y=0.0) for t in range(3)])
    req = QSRlib_Request_Message(which_qsr=["argd", "qtccs"], input_data=world,
                                 dynamic_args={"argd": {"qsr_relations_and_values": {"near": 1.5, "far": 5}}})
    for t in (res := QSRlib().request_qsrs(req_msg=req)).qsrs.get_sorted_timestamps():
        print(t, {k: v.qsr for k, v in res.qsrs.trace[t].qsrs.items()})

Served: `argd`, `cardir`, `mos`, `qtcbs`, `qtccs`, value for value QSRLib's (tests/qsrlib_reference.py),
with QSRLib's parameters in `dynamic_args` (`quantisation_factor`, `qsr_relations_and_values`,
`validate`, `no_collapse`, `qsrs_for`, the `qtcs` and `for_all_qsrs` namespaces) and defaults
(quantisation 0). The frames are computed at once with numpy, not one QSR at a time.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime
from typing import Any

import numpy as np

from agent.core import features as F

QTC_DEFAULTS: Mapping[str, Any] = {"quantisation_factor": 0.0, "validate": True, "no_collapse": False}
"""QSRLib's defaults for qtcbs and qtccs."""

SYMBOLS = ("-", "0", "+")
"""QTC symbols by code (features' 0 1 2)."""


class QSRlibError(ValueError):
    """A request QSRLib would refuse: an unknown QSR, a missing or bad parameter, missing data."""


# --- QSRLib's input and output types ------------------------------------------------------------

class Object_State:  # noqa: N801 (QSRLib's names)
    """One object at one timestamp (qsrlib_io.world_trace.Object_State): x, y and optionally z; sizes
    and any other keyword QSRLib takes are kept but not used by the QSRs served here."""

    def __init__(self, name: str, timestamp: float, x: float = math.nan, y: float = math.nan, z: float = math.nan,
                 xsize: float = math.nan, ysize: float = math.nan, zsize: float = math.nan, **kwargs: Any) -> None:
        self.name = name
        self.timestamp = timestamp
        self.x, self.y, self.z = float(x), float(y), float(z)
        self.xsize, self.ysize, self.zsize = float(xsize), float(ysize), float(zsize)
        self.args = kwargs
        """Other keywords (object_type, rotation...), kept as given."""


class World_State:  # noqa: N801
    """The objects at one timestamp."""

    def __init__(self, timestamp: float, objects: Mapping[str, Object_State] | None = None) -> None:
        self.timestamp = timestamp
        self.objects: dict[str, Object_State] = dict(objects or {})

    def add_object_state(self, object_state: Object_State) -> None:
        self.objects[object_state.name] = object_state


class World_Trace:  # noqa: N801
    """Object states over time (qsrlib_io.world_trace.World_Trace)."""

    def __init__(self, description: str = "", trace: Mapping[float, World_State] | None = None) -> None:
        self.description = description
        self.trace: dict[float, World_State] = dict(trace or {})

    def add_object_state(self, object_state: Object_State, timestamp: float | None = None) -> None:
        t = object_state.timestamp if timestamp is None else timestamp
        self.trace.setdefault(t, World_State(t)).add_object_state(object_state)

    def add_object_state_series(self, object_states: Iterable[Object_State]) -> None:
        for s in object_states:
            self.add_object_state(s)

    def get_sorted_timestamps(self) -> list[float]:
        return sorted(self.trace)

    @classmethod
    def from_arrays(cls, timestamps: Sequence[float], objects: Sequence[str], pos: np.ndarray,
                    z: np.ndarray | None = None) -> "World_Trace":
        """A trace of positions (n_frames, n_objects, 2) and heights (n_frames, n_objects) or None."""
        world = cls()
        for i, t in enumerate(timestamps):
            for j, name in enumerate(objects):
                world.add_object_state(Object_State(name=name, timestamp=t, x=pos[i, j, 0], y=pos[i, j, 1],
                                                    z=math.nan if z is None else z[i, j]))
        return world


class QSR:
    """One QSR result (qsrlib_io.world_qsr_trace.QSR): `qsr` maps each QSR's name to its value."""

    def __init__(self, timestamp: float, between: str, qsr: Mapping[str, str]) -> None:
        self.timestamp = timestamp
        self.between = between
        """'o1' for mos, 'o1,o2' for a pair."""
        self.qsr = dict(qsr)


class World_QSR_State:  # noqa: N801
    """The QSRs at one timestamp, by `between`."""

    def __init__(self, timestamp: float, qsrs: Mapping[str, QSR] | None = None) -> None:
        self.timestamp = timestamp
        self.qsrs: dict[str, QSR] = dict(qsrs or {})

    def add_qsr(self, qsr: QSR) -> None:
        if qsr.between in self.qsrs:
            self.qsrs[qsr.between].qsr.update(qsr.qsr)
        else:
            self.qsrs[qsr.between] = qsr


class World_QSR_Trace:  # noqa: N801
    """QSRs over time (qsrlib_io.world_qsr_trace.World_QSR_Trace)."""

    def __init__(self, qsr_type: str, trace: Mapping[float, World_QSR_State] | None = None) -> None:
        self.qsr_type = qsr_type
        self.trace: dict[float, World_QSR_State] = dict(trace or {})

    def add_qsr(self, qsr: QSR, timestamp: float) -> None:
        self.trace.setdefault(timestamp, World_QSR_State(timestamp)).add_qsr(qsr)

    def get_sorted_timestamps(self) -> list[float]:
        return sorted(self.trace)


class QSRlib_Request_Message:  # noqa: N801
    """What to compute: `which_qsr` (a name or a list of names), `input_data` (a World_Trace), `dynamic_args`."""

    def __init__(self, which_qsr: str | Sequence[str], input_data: World_Trace,
                 dynamic_args: Mapping[str, Any] | None = None, req_made_at: datetime | None = None) -> None:
        self.which_qsr = which_qsr
        self.input_data = input_data
        self.dynamic_args = dict(dynamic_args or {})
        self.made_at = req_made_at or datetime.now()


class QSRlib_Response_Message:  # noqa: N801
    """The computed QSRs (`qsrs`, a World_QSR_Trace) and when the request was made, received and finished."""

    def __init__(self, qsrs: World_QSR_Trace, req_made_at: datetime, req_received_at: datetime,
                 req_finished_at: datetime) -> None:
        self.qsrs = qsrs
        self.req_made_at = req_made_at
        self.req_received_at = req_received_at
        self.req_finished_at = req_finished_at


# --- the computation ------------------------------------------------------------------------------

def argd_codes(pos: np.ndarray, z: np.ndarray | None, thresholds: Sequence[float]) -> np.ndarray:
    """QSRLib argd for every ordered pair: the index of the first sorted threshold >= the distance,
    past the last the last label; 3-D where both heights are given (not NaN), as QSRLib does.
    Shape (n_frames, n_objects, n_objects); the diagonal is F.UNDEFINED."""
    d2 = np.square(pos[:, :, None, :] - pos[:, None, :, :]).sum(axis=-1)
    if z is not None:
        dz = z[:, :, None] - z[:, None, :]
        d2 = np.where(np.isnan(dz), d2, d2 + np.square(dz))
    codes = np.searchsorted(np.asarray(thresholds, dtype=float), np.sqrt(d2), side="left")
    codes = np.minimum(codes, len(thresholds) - 1).astype(np.int8)
    idx = np.arange(pos.shape[1])
    codes[:, idx, idx] = F.UNDEFINED
    return codes


def qtc_collapse(states: np.ndarray) -> np.ndarray:
    """QSRLib's _collapse_similar_states: adjacent equal states once (rows of -1/0/1)."""
    if len(states) < 2:
        return states
    return states[np.concatenate(([True], np.any(states[1:] != states[:-1], axis=1)))]


def qtc_validate(states: np.ndarray) -> np.ndarray:
    """QSRLib's _validate_qtc_sequence: transitional states inserted where a symbol jumps from - to +
    (or back) or two symbols change against the conceptual neighbourhood (rows of -1/0/1)."""
    if len(states) < 2:
        return states
    legal = [states[0]]
    for i in range(1, len(states)):
        insert = states[i].copy()
        insert[np.abs(states[i - 1] - insert) > 1] = 0
        for j1 in range(len(insert) - 1):
            for j2 in range(j1 + 1, len(insert)):
                prev, new = states[i - 1, [j1, j2]], insert[[j1, j2]]
                if np.abs(prev).sum() == 1 and np.abs(new).sum() == 1:
                    if np.abs(prev - new).max() > 0 and (prev - new).sum() != 1:
                        insert[[j1, j2]] = 0
        if not np.array_equal(insert, states[i]):
            legal.append(insert)
        legal.append(states[i])
    return np.array(legal)


def _params(dynamic_args: Mapping[str, Any], name: str, defaults: Mapping[str, Any],
            namespaces: Sequence[str] = ()) -> dict[str, Any]:
    """QSRLib's parameter lookup: defaults, then for_all_qsrs, then the family (qtcs), then the QSR's own."""
    out = dict(defaults)
    for space in ("for_all_qsrs", *namespaces, name):
        given = dynamic_args.get(space) or {}
        if not isinstance(given, Mapping):
            raise QSRlibError(f"dynamic_args[{space!r}] must be a dict, got {type(given).__name__}")
        out.update({k: v for k, v in given.items() if k in defaults or k == "qsrs_for"})
        unknown = sorted(set(given) - set(defaults) - {"qsrs_for"}) if space == name else []
        if unknown:
            raise QSRlibError(f"{unknown[0]} is an unknown parameter of {name}; known: {', '.join(defaults)}")
    return out


def _quantisation(value: Any, name: str) -> float:
    try:
        q = float(value)
    except (TypeError, ValueError):
        raise QSRlibError(f"{name}: quantisation_factor must be a number, got {value!r}") from None
    if not (math.isfinite(q) and q >= 0):
        raise QSRlibError(f"{name}: quantisation_factor must be >= 0, got {value!r}")
    return q


class _Input:
    """A World_Trace as arrays: timestamps, objects (first appearance), pos (NaN where absent), z."""

    def __init__(self, world: World_Trace) -> None:
        if not isinstance(world, World_Trace):
            raise QSRlibError(f"input_data must be a World_Trace, got {type(world).__name__}")
        self.timestamps = world.get_sorted_timestamps()
        names: dict[str, None] = {}
        for t in self.timestamps:
            names.update(dict.fromkeys(world.trace[t].objects))
        self.objects = tuple(names)
        index = {o: j for j, o in enumerate(self.objects)}
        shape = (len(self.timestamps), len(self.objects))
        xyz = np.full(shape + (3,), np.nan)
        for i, t in enumerate(self.timestamps):
            for name, s in world.trace[t].objects.items():
                xyz[i, index[name]] = (s.x, s.y, s.z)
        self.present = ~np.isnan(xyz[..., :2]).any(axis=-1)
        self.pos = np.where(self.present[..., None], xyz[..., :2], 0.0)
        self.z = xyz[..., 2] if not np.isnan(xyz[..., 2]).all() else None
        self.track = F.Track(self.pos)

    def pairs(self, qsrs_for: Any) -> list[tuple[int, int]]:
        if qsrs_for is None:
            return [(i, j) for i, j in itertools.permutations(range(len(self.objects)), 2)]
        index = {o: j for j, o in enumerate(self.objects)}
        return [(index[a], index[b]) for a, b in (tuple(p) for p in qsrs_for if isinstance(p, (list, tuple)) and len(p) == 2)
                if a in index and b in index]

    def singles(self, qsrs_for: Any) -> list[int]:
        if qsrs_for is None:
            return list(range(len(self.objects)))
        index = {o: j for j, o in enumerate(self.objects)}
        return [index[o] for o in qsrs_for if isinstance(o, str) and o in index]


def _between(data: _Input, i: int, j: int | None = None) -> str:
    return data.objects[i] if j is None else f"{data.objects[i]},{data.objects[j]}"


def _pairwise(out: World_QSR_Trace, name: str, data: _Input, codes: np.ndarray, labels: Sequence[str],
              pairs: list[tuple[int, int]], first: int = 0) -> None:
    for t in range(first, len(data.timestamps)):
        for i, j in pairs:
            if data.present[t, i] and data.present[t, j] and (first == 0 or (data.present[t - 1, i] and data.present[t - 1, j])):
                out.add_qsr(QSR(data.timestamps[t], _between(data, i, j), {name: labels[codes[t, i, j]]}), data.timestamps[t])


def _qtc(out: World_QSR_Trace, name: str, data: _Input, params: Mapping[str, Any], pairs: list[tuple[int, int]]) -> None:
    q = _quantisation(params["quantisation_factor"], name)
    if not isinstance(params["validate"], bool) or not isinstance(params["no_collapse"], bool):
        raise QSRlibError(f"{name}: 'no_collapse' and 'validate' have to be boolean values")
    if len(data.timestamps) < 2:
        raise QSRlibError(f"{name}: data for at least two separate timesteps has to be provided")
    if not data.present.all():
        raise QSRlibError(f"{name}: every object has to be present at every timestep")
    width = 2 if name == "qtcbs" else 4
    codes = F.qtc_c(data.track, q)[..., :width].astype(np.int64) - 1  # -1 0 +1
    for i, j in pairs:
        states = codes[1:, i, j]
        if params["no_collapse"] and not params["validate"]:
            stamps = data.timestamps[1:]  # QSRLib's post-processing: one state per frame from the second
        else:
            if not params["no_collapse"]:
                states = qtc_collapse(states)
            if params["validate"]:
                states = qtc_validate(states)
            stamps = list(range(1, len(states) + 1))  # QSRLib numbers collapsed or validated states 1, 2, ...
        for t, state in zip(stamps, states):
            out.add_qsr(QSR(t, _between(data, i, j), {name: ",".join(SYMBOLS[v + 1] for v in state)}), t)


def _compute(name: str, data: _Input, dynamic_args: Mapping[str, Any], out: World_QSR_Trace) -> None:
    if name == "cardir":
        params = _params(dynamic_args, name, {})
        codes = F.FEATURES["cardir"].compute(data.track, {})
        _pairwise(out, name, data, codes, F.CARDIR.alphabet, data.pairs(params.get("qsrs_for")))
    elif name == "argd":
        params = _params(dynamic_args, name, {"qsr_relations_and_values": None})
        relations = params["qsr_relations_and_values"]
        if not isinstance(relations, Mapping) or not relations:
            raise QSRlibError("argd: dynamic_args['argd']['qsr_relations_and_values'] not set (a dict label: threshold)")
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in relations.values()):
            raise QSRlibError("argd: qsr_relations_and_values must be a dict of str: float|int")
        ordered = sorted(relations.items(), key=lambda kv: kv[1])
        codes = argd_codes(data.pos, data.z, [v for _, v in ordered])
        _pairwise(out, name, data, codes, [k for k, _ in ordered], data.pairs(params.get("qsrs_for")))
    elif name == "mos":
        params = _params(dynamic_args, name, {"quantisation_factor": 0.0})
        q = _quantisation(params["quantisation_factor"], name)
        codes = F.MOS.compute(data.track, {"q": q})
        for t in range(1, len(data.timestamps)):
            for i in data.singles(params.get("qsrs_for")):
                if data.present[t, i] and data.present[t - 1, i]:
                    out.add_qsr(QSR(data.timestamps[t], _between(data, i), {name: F.MOS.alphabet[codes[t, i]]}),
                                data.timestamps[t])
    elif name in ("qtcbs", "qtccs"):
        params = _params(dynamic_args, name, QTC_DEFAULTS, ("qtcs",))
        _qtc(out, name, data, params, data.pairs(params.get("qsrs_for")))
    else:
        raise QSRlibError(f"QSR {name!r} is not served here; served: {', '.join(QSRlib.qsrs_registry)}")


class QSRlib:
    """Answers QSRlib_Request_Messages (qsrlib.qsrlib.QSRlib)."""

    qsrs_registry: Mapping[str, str] = {
        "argd": "argument distances (QSRLib's QDC with user thresholds)",
        "cardir": "cardinal direction",
        "mos": "moving or stationary",
        "qtcbs": "QTC_B simplified",
        "qtccs": "QTC_C simplified",
    }
    """The QSRs served, by QSRLib's names."""

    def __init__(self, help: bool = False) -> None:  # noqa: A002 (QSRLib's keyword)
        if help:
            print("QSRs served:", ", ".join(self.qsrs_registry))

    def request_qsrs(self, req_msg: QSRlib_Request_Message) -> QSRlib_Response_Message:
        received = datetime.now()
        names = [req_msg.which_qsr] if isinstance(req_msg.which_qsr, str) else list(req_msg.which_qsr)
        unknown = [n for n in names if n not in self.qsrs_registry]
        if unknown:
            raise QSRlibError(f"QSR {unknown[0]!r} is not served here; served: {', '.join(self.qsrs_registry)}")
        data = _Input(req_msg.input_data)
        out = World_QSR_Trace(qsr_type=names[0] if len(names) == 1 else "multiple")
        for name in names:
            _compute(name, data, req_msg.dynamic_args, out)
        return QSRlib_Response_Message(out, req_msg.made_at, received, datetime.now())
