"""The browser page's server: Starlette (HTTP and WebSockets) under uvicorn, bridging each tab to
one dialogue session on the zenoh API (docs/web.md).

One `Tab` per WebSocket: it opens a dialogue session for the tab, forwards what the person types,
says (push-to-talk audio) and drags, records the drag from scene/poses as the demonstration, and
sends the page the agent's turns, states, transcripts and spoken replies, the live table, the last
performance and what the agent knows. Zenoh callbacks reach the event loop only through
`loop.call_soon_threadsafe`; blocking bus calls run in worker threads (`asyncio.to_thread`), so the
loop never waits on zenoh.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import io
import json
import logging
import math
import socket
import threading
import wave
from collections import deque
from collections.abc import Callable, Mapping
from importlib import resources
from typing import Any

import numpy as np
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from agent.bus.messages import Act, DragKind, Expects, MessageError, ScenePoses
from agent.bus.node import RemoteError
from agent.web.address import DEFAULT_HOST, DEFAULT_PORT, NotLoopback, check_host
from agent.web.bus import BusUnavailable, SessionEvent, WebBus, encode_for_browser

_LOGGER = logging.getLogger(__name__)

POSE_HISTORY = 6000
"""Pose frames the server keeps (a little over three minutes at 30 Hz): the last performance is
cut from them."""
MAX_TEXT = 2000
"""Longest line the page may send as one utterance."""
MAX_AUDIO_S = 30.0
"""Longest push-to-talk utterance; later samples are dropped."""
RESUME_S = 60.0
"""A tab whose connection dropped (a reload, a network hiccup) keeps its conversation this long."""
LOGGED = frozenset({"session", "turn", "state", "input", "notice", "demonstrated"})
"""Messages a tab replays to its page when it comes back: the conversation as the person saw it."""
SEND_QUEUE = 256
"""Messages waiting for a slow tab; past this, live pose frames are skipped (never turns)."""

ROLE_NAMES = {"agent": "The agent", "sim": "The simulator", "asr": "Speech recognition", "tts": "Spoken replies"}


def basic_auth(passwords: Mapping[str, str]) -> Callable[[Any], str | None]:
    """An `authenticate` for create_app: HTTP Basic credentials checked against `passwords`
    (user -> password, e.g. the secure profile's users); the user name, or None to refuse.
    Compared in constant time; only over TLS is the password not readable on the way."""
    import base64
    import hmac

    known = {u.encode("utf-8"): p.encode("utf-8") for u, p in passwords.items()}

    def authenticate(conn: Any) -> str | None:
        header = conn.headers.get("authorization", "")
        scheme, _, value = header.partition(" ")
        if scheme.lower() != "basic":
            return None
        try:
            user, sep, password = base64.b64decode(value.strip(), validate=True).partition(b":")
        except ValueError:
            return None
        expected = known.get(user)
        if not sep or expected is None or not hmac.compare_digest(password, expected):
            return None
        return user.decode("utf-8")

    return authenticate


def wav_bytes(pcm: bytes, rate: int = 16000) -> bytes:
    """s16le mono PCM as a WAV file (what the page plays)."""
    out = io.BytesIO()
    with wave.open(out, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm)
    return out.getvalue()


def css_colour(colour: str) -> str:
    """A block's colour as '#rrggbb', as the simulator draws it (sim.scene's palette); grey when unknown."""
    from sim.scene import SceneError, colour_rgb

    try:
        rgb = colour_rgb(colour)
    except SceneError:
        return "#888888"
    return "#" + "".join(f"{round(255 * v):02x}" for v in rgb)


def frame_json(frame: ScenePoses) -> dict[str, Any]:
    """A pose frame as the page draws it: metres and radians, colours as CSS."""
    return {"t": frame.t, "objects": [{"id": o.id, "colour": o.colour, "rgb": css_colour(o.colour), "size": o.size,
                                       "x": o.position[0], "y": o.position[1], "z": o.position[2], "yaw": o.yaw}
                                      for o in frame.objects]}


def last_performance(history: list[tuple[float, ScenePoses]], since: float) -> list[ScenePoses]:
    """The frames of the last performance in `history` ((arrival time, frame), oldest first), up
    to now: from the sim/reset that set up its scene (where the frame time starts again) or from
    `since` (the arrival of perform_start) when no reset came after that; frames whose time does not
    advance are left out."""
    start = 0
    for i in range(len(history) - 1, 0, -1):
        if history[i][1].t < history[i - 1][1].t:
            start = i
            break
    if start == 0 or history[start][0] < since - 60.0:
        start = next((i for i, (at, _) in enumerate(history) if at >= since), len(history))
    out: list[ScenePoses] = []
    for _, frame in history[start:]:
        if not out or frame.t > out[-1].t:
            out.append(frame)
    return out


MOVED_BLOCKS = 0.2
"""A performance whose blocks all stay within this many block sizes of where it set them up moved
nothing: there is nothing to replay."""


def moved_anything(frames: list[ScenePoses]) -> bool:
    """Whether some block moved in these frames (more than MOVED_BLOCKS of its size from where the
    first frame shows it)."""
    if len(frames) < 2:
        return False
    first = {o.id: o for o in frames[0].objects}
    for frame in frames[1:]:
        for o in frame.objects:
            start = first.get(o.id)
            if start is not None and math.dist(o.position[:2], start.position[:2]) > MOVED_BLOCKS * o.size:
                return True
    return False


class Hub:
    """One identity the server speaks to the bus as (anonymous on loopback; each user of the secure
    profile its own): its WebBus, the tabs that use it and what its bus shows. Lives on the event
    loop's thread."""

    def __init__(self, bus_factory: Callable[..., contextlib.AbstractContextManager[WebBus]], user: str = "") -> None:
        self.bus_factory = bus_factory
        self.user = user
        """The user name ('' for the anonymous loopback page)."""
        self.bus: WebBus | None = None
        self.loop: asyncio.AbstractEventLoop | None = None
        self.tabs: set[Tab] = set()
        self.roles: dict[str, int] = {}
        self.history: deque[tuple[float, ScenePoses]] = deque(maxlen=POSE_HISTORY)
        self.table: list[float] | None = None
        self.detached: dict[str, tuple[Tab, asyncio.TimerHandle]] = {}
        """Tabs whose page went away, by resume token, each with the timer that ends it."""
        self._stack = contextlib.ExitStack()

    def detach(self, tab: "Tab") -> None:
        """The tab's page went away: keep its conversation for RESUME_S seconds."""
        self.tabs.discard(tab)
        tab.detach()
        timer = self.loop.call_later(RESUME_S, lambda: asyncio.ensure_future(self._expire(tab.token)))
        self.detached[tab.token] = (tab, timer)

    def resume(self, token: str | None) -> "Tab | None":
        """The detached tab with `token`, taken back; None when there is none (or it expired)."""
        found = self.detached.pop(token or "", None)
        if found is None:
            return None
        tab, timer = found
        timer.cancel()
        return tab

    async def _expire(self, token: str) -> None:
        found = self.detached.pop(token, None)
        if found is not None:
            await found[0].close()

    # --- lifetime -----------------------------------------------------------------------------

    async def open(self) -> "Hub":
        self.loop = asyncio.get_running_loop()
        self.bus = await asyncio.to_thread(
            lambda: self._stack.enter_context(self.bus_factory(user=self.user, on_poses=self._poses_from_zenoh,
                                                               on_presence=self._presence_from_zenoh)))
        self.roles = self.bus.roles()
        return self

    async def close(self) -> None:
        for tab, timer in list(self.detached.values()):
            timer.cancel()
            await tab.close()
        self.detached.clear()
        for tab in list(self.tabs):
            await tab.close()
        await asyncio.to_thread(self._stack.close)

    # --- from zenoh's threads: only hand over to the loop -----------------------------------

    def _poses_from_zenoh(self, frame: ScenePoses) -> None:
        if self.loop is not None:
            self.loop.call_soon_threadsafe(self._poses, frame)

    def _presence_from_zenoh(self, roles: Mapping[str, int]) -> None:
        if self.loop is not None:
            self.loop.call_soon_threadsafe(self._presence, dict(roles))

    # --- on the loop -------------------------------------------------------------------------------

    def _poses(self, frame: ScenePoses) -> None:
        self.history.append((self.loop.time(), frame))
        ids = sorted(o.id for o in frame.objects)
        if self.history and len(self.history) > 1 and sorted(o.id for o in self.history[-2][1].objects) != ids:
            self.table = None  # a new scene: ask its table again
        if self.table is None and self.roles.get("sim"):
            self.table = []  # asked once
            asyncio.ensure_future(self._ask_table())
        for tab in self.tabs:
            tab.frame(frame)

    async def _ask_table(self) -> None:
        try:
            state = await asyncio.to_thread(self.bus.sim_state)
            self.table = [float(v) for v in state.scene["table"]["size"]]
        except (BusUnavailable, RemoteError, MessageError, KeyError, TypeError) as err:
            _LOGGER.info("web: no table size from the simulator: %s", err)
            self.table = None
            return
        for tab in self.tabs:
            tab.send({"type": "table", "size": self.table})

    def _presence(self, roles: dict[str, int]) -> None:
        came = {r for r in roles if not self.roles.get(r)}
        self.roles = roles
        if "sim" in came:
            self.table = None
        for tab in self.tabs:
            tab.presence(came)

    def status(self) -> dict[str, Any]:
        """Which peers the page needs are alive, and what to tell the person about the missing ones."""
        alive = {r: bool(self.roles.get(r)) for r in ROLE_NAMES}
        notes = []
        if not alive["agent"]:
            notes.append("The agent is not running, so nobody will answer. Start it with `showme run` "
                         "(or `showme web` on its own, which starts it in the same process).")
        if not alive["sim"]:
            notes.append("The simulator is not running, so blocks cannot be dragged here (the table shows only "
                         "what a camera tracker sees, if one runs). Start it with `showme sim`, or `showme run` "
                         "without --no-sim.")
        if alive["agent"] and not alive["asr"]:
            notes.append("Speech recognition is off, so the talk button is disabled: start `showme web` without "
                         "--no-voice, or `showme run` with --voice.")
        login = {}
        if self.user:  # the secure profile's login
            teacher = bool(getattr(self.bus, "may_teach", True))
            login = {"user": self.user, "teacher": teacher}
            if not teacher:
                notes.append(f"You are logged in as {self.user}: you can ask the agent to do what it knows; only a "
                             "teacher can move the blocks and show it new actions.")
        return {"type": "status", **alive, **login, "notes": notes}


class Tab:
    """One browser tab: one WebSocket and one dialogue session."""

    def __init__(self, hub: Hub, ws: WebSocket) -> None:
        import uuid

        self.hub = hub
        self.ws: WebSocket | None = ws
        """The page's connection; None while the page is away (see Hub.detach)."""
        self.token = uuid.uuid4().hex
        """The page gives it back when it reconnects (a reload) to take up this conversation again."""
        self.log: list[dict[str, Any]] = []
        """What the page was told of the conversation (LOGGED types), replayed when it comes back."""
        self.sid: str | None = None
        self.conv: Any = None
        """The tab's dialogue session (agent.web.bus.WebConversation), once the agent opened it."""
        self.out: asyncio.Queue[Any] = asyncio.Queue()
        self.recording: list[ScenePoses] | None = None
        self.demo: Any = None
        """The last demonstration this tab sent (agent.core.concepts.Demonstration)."""
        self.questions: list[tuple[str, dict]] = []
        """(text, question) of each question asked since that demonstration."""
        self.performing_since: float | None = None
        self.performing_done = False
        """A performance has ended in this conversation (one that moved nothing leaves nothing to replay)."""
        self.performance: list[dict] = []
        """The last performance's frames, as the page draws them."""
        self.audio: Any = None
        self.audio_samples = 0
        self.audio_talk: Any = None
        """The page's number of the press being streamed ("talk" in its mic ops)."""
        self._audio_stats = [0, 0.0, 0]
        """Of the press being streamed: chunks, sum of squares, peak (logged when it ends)."""
        self._starting = False
        self._closed = False
        self._own_demo = False
        """The demonstration the agent understands next is the one this tab recorded (not shown again)."""
        self._pose_pending: dict | None = None
        self._drag_task: asyncio.Task | None = None
        self._drag_next: tuple[DragKind, float, float] | None = None
        self._pointer_at: tuple[float, float] | None = None
        """Where this tab's pointer holds a block, None when it holds none."""

    # --- sending ---------------------------------------------------------------------------------

    def send(self, msg: dict[str, Any] | bytes) -> None:
        if self._closed:
            return
        if isinstance(msg, dict) and msg.get("type") in LOGGED:
            self.log.append(msg)
        if self.ws is not None:
            self.out.put_nowait(msg)

    def detach(self) -> None:
        """The page went away: nothing more is sent until `attach`; a recording in progress is dropped."""
        self.ws = None
        self.recording = None
        self.out.put_nowait(None)  # ends the sender
        self.out = asyncio.Queue()
        self._pose_pending = None

    def attach(self, ws: WebSocket) -> None:
        """The page came back: tell it the conversation so far, then carry on."""
        self.ws = ws
        for msg in self.log:
            self.out.put_nowait(msg)
        if self.performance:
            self.out.put_nowait({"type": "performance", "frames": self.performance, "fresh": False, "quiet": True})

    def frame(self, frame: ScenePoses) -> None:
        if self.recording is not None:
            self.recording.append(frame)
        first = self._pose_pending is None
        self._pose_pending = frame_json(frame)
        if first:  # one live frame waits at a time: a slow tab sees the newest, not a backlog
            self.send({"type": "poses"})

    def presence(self, came: set[str]) -> None:
        self.send(self.hub.status())
        if "agent" in came and self.sid is None:
            asyncio.ensure_future(self.start())
        if self.hub.table:
            self.send({"type": "table", "size": self.hub.table})

    async def sender(self) -> None:
        out, ws = self.out, self.ws
        while True:
            msg = await out.get()
            if msg is None or ws is None:
                return
            if isinstance(msg, bytes):
                await ws.send_bytes(msg)
            elif msg.get("type") == "poses":
                pose, self._pose_pending = self._pose_pending, None
                if pose is not None:
                    await ws.send_text(json.dumps({"type": "poses", "frame": pose}))
            else:
                await ws.send_text(json.dumps(msg))

    # --- the session ---------------------------------------------------------------------------

    async def start(self) -> None:
        if self.sid is not None or self._starting or self._closed:
            return
        self._starting = True
        loop = self.hub.loop
        try:
            conv = await self.hub.bus.conversation(lambda ev: loop.call_soon_threadsafe(self._event, ev)).open()
        except (BusUnavailable, RemoteError, MessageError) as err:
            self.send({"type": "notice", "text": _plain(err, "The agent did not open a conversation")})
            return
        finally:
            self._starting = False
        if self._closed:  # the tab went away while the agent opened it
            await conv.close()
            return
        self.conv, self.sid = conv, conv.sid
        sid = conv.sid
        self.send({"type": "session", "session_id": sid, "token": self.token})
        _LOGGER.info("web: tab opened session %s", sid)

    def _event(self, ev: SessionEvent) -> None:
        if self._closed:
            return
        if ev.kind == "turn":
            turn = ev.data
            if turn.act == Act.ASK_CONFIRM and turn.question is not None:
                self.questions.append((turn.text, dataclasses.asdict(turn.question)))
            if turn.act == Act.PERFORM_START:
                self.performing_since = self.hub.loop.time()
            if turn.act == Act.PERFORM_DONE:
                self._performed()
            self.send({"type": "turn", **encode_for_browser(turn), "from": (ev.source or "").split("/")[0]})
        elif ev.kind == "state":
            self.send({"type": "state", **encode_for_browser(ev.data)})
        elif ev.kind == "input":
            if ev.source != self.hub.bus.source:  # this tab's own lines are shown as they are sent
                self.send({"type": "input", "text": ev.data.text, "modality": ev.data.modality.value})
        elif ev.kind in ("partial", "transcript"):
            self.send({"type": ev.kind, "text": ev.data.text})
        elif ev.kind == "understood":
            # a demonstration this tab did not draw as it was made (typed moves, a recording sent from
            # elsewhere): the page shows it on the table, as the agent understood it
            if self._own_demo:
                self._own_demo = False
            elif ev.data.frames:
                self.send({"type": "shown", "frames": [frame_json(f) for f in ev.data.frames]})
        elif ev.kind == "setup":
            # where the typed demonstration begins ("first put the red block to the north of ..."): the
            # page holds the table so until the demonstration is shown, or the lesson moves on
            self.send({"type": "setup", "frame": frame_json(ev.data.frame), "placed": list(ev.data.placed)})
        elif ev.kind == "speech":
            self.send(wav_bytes(ev.data))
        elif ev.kind == "error":
            if ev.data.code == "unknown_session":
                self.send({"type": "notice", "text": "The agent no longer knows this conversation (it may have "
                                                     "restarted): starting a new one."})
                asyncio.ensure_future(self._restart())
            else:
                _LOGGER.info("web: session %s: error %s: %s", self.sid, ev.data.code, ev.data.message)

    def _performed(self) -> None:
        since = self.performing_since if self.performing_since is not None else self.hub.loop.time() - 60.0
        self.performing_since = None
        self.performing_done = True
        frames = last_performance(list(self.hub.history), since)
        # a performance that moved nothing (no plan, refused) leaves nothing to replay, not the one before it
        self.performance = [frame_json(f) for f in frames] if moved_anything(frames) else []
        self.send({"type": "performance", "frames": self.performance, "fresh": True, "quiet": not self.performance})

    async def _restart(self) -> None:
        await self._end()
        await self.start()

    async def _end(self) -> None:
        conv = self.conv
        self.sid = self.conv = None
        if conv is not None:
            await conv.close(end=bool(self.hub.roles.get("agent")))

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.out.put_nowait(None)
        await self._end_talk()
        if self._pointer_at is not None:  # the tab went away holding a block: put it down
            with contextlib.suppress(BusUnavailable, RemoteError, MessageError):
                await asyncio.to_thread(self.hub.bus.drag, DragKind.RELEASE, *self._pointer_at)
        await self._end()

    # --- from the page -----------------------------------------------------------------------

    async def handle_text(self, raw: str) -> None:
        try:
            msg = json.loads(raw)
            op = msg["op"]
        except (ValueError, KeyError, TypeError):
            self.send({"type": "notice", "text": "The page sent something the server does not understand."})
            return
        handler = getattr(self, f"_op_{op}", None) if isinstance(op, str) and op.isidentifier() else None
        if handler is None:
            self.send({"type": "notice", "text": f"The page asked for {str(op)[:40]!r}, which the server does not do."})
            return
        try:
            await handler(msg)
        except BusUnavailable as err:
            self.send({"type": "notice", "text": f"{err}."})
        except PermissionError as err:  # the secure profile's role
            self.send({"type": "notice", "text": str(err)})
        except (RemoteError, MessageError, ValueError, TypeError, KeyError) as err:
            _LOGGER.info("web: %s from the page failed: %s", op, err)
            self.send({"type": "notice", "text": _plain(err, "That did not work")})

    def _need_session(self) -> str:
        if self.sid is None or self.conv is None:
            raise BusUnavailable("The agent is not running, so there is nobody to talk to yet")
        return self.sid

    async def _op_say(self, msg: Mapping[str, Any]) -> None:
        text = str(msg.get("text", "")).strip()
        if not text:
            return
        if len(text) > MAX_TEXT:
            raise ValueError(f"That is too long to say at once ({len(text)} characters; at most {MAX_TEXT}).")
        self._need_session()
        self.send({"type": "input", "text": text, "modality": "text"})
        await self.conv.say(text)

    def _need_teacher(self) -> None:
        if not self.hub.bus.may_teach:
            raise PermissionError(f"Only a teacher can move the blocks and show me new actions; you are logged in as "
                             f"{self.hub.user}, who can ask me to do what I know.")

    async def _op_record(self, msg: Mapping[str, Any]) -> None:
        self._need_teacher()
        if msg.get("on"):
            self.recording = []
            self.send({"type": "recording", "on": True})
            return
        frames, self.recording = self.recording, None
        self.send({"type": "recording", "on": False})
        if frames is None:
            return
        self._need_session()
        demo = await asyncio.to_thread(_demonstration, frames)
        if isinstance(demo, str):
            self.send({"type": "notice", "text": demo})
            return
        from sim.capture import demo_message

        self.demo, self.questions = demo, []
        self._own_demo = True  # drawn on the page as it was dragged
        await self.conv.show(demo_message(demo))
        self.send({"type": "demonstrated", "n_frames": int(demo.n_frames), "seconds": round(float(demo.t[-1]), 2)})

    async def _op_drag(self, msg: Mapping[str, Any]) -> None:
        kind = DragKind(msg["kind"])
        if kind is DragKind.PRESS:
            self._need_teacher()
        elif self._pointer_at is None and not self.hub.bus.may_teach:
            return
        x, y = float(msg["x"]), float(msg["y"])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError("The pointer was not on the table.")
        if not self.hub.roles.get("sim"):
            raise BusUnavailable("The simulator is not running, so the blocks cannot be moved")
        if kind is DragKind.MOVE:
            # Moves coalesce: while one is on its way to the simulator only the newest waits behind it.
            self._drag_next = (kind, x, y)
            if self._drag_task is None or self._drag_task.done():
                self._drag_task = asyncio.ensure_future(self._drag_moves())
            return
        if self._drag_task is not None:
            await self._drag_task  # the moves before a press or release go first
        self._drag_next = None
        await self._drag_send(kind, x, y)

    async def _drag_moves(self) -> None:
        while self._drag_next is not None:
            kind, x, y = self._drag_next
            self._drag_next = None
            try:
                await self._drag_send(kind, x, y)
            except (BusUnavailable, RemoteError) as err:
                self.send({"type": "notice", "text": _plain(err, "The block could not be moved")})
                self._drag_next = None
                return

    async def _drag_send(self, kind: DragKind, x: float, y: float) -> None:
        held = await asyncio.to_thread(self.hub.bus.drag, kind, x, y)
        self._pointer_at = (x, y) if kind is not DragKind.RELEASE and held is not None else None
        if kind is not DragKind.MOVE:
            self.send({"type": "held", "obj": held if kind is DragKind.PRESS else None})

    async def _op_mic(self, msg: Mapping[str, Any]) -> None:
        talk = msg.get("talk")
        if msg.get("on"):
            sid = self._need_session()
            if not self.hub.roles.get("asr"):
                raise BusUnavailable("Speech recognition is not running (start the agent with --voice)")
            await self._end_talk()
            self.audio = await asyncio.to_thread(self.hub.bus.audio, sid)
            self.audio_talk = talk
            return
        if talk is not None and talk != self.audio_talk:
            return  # the end of an earlier press, after a newer one began: that one goes on
        await self._end_talk()

    async def _end_talk(self) -> None:
        audio, self.audio = self.audio, None
        if audio is None:
            return
        n, sq, peak = self._audio_stats
        _LOGGER.info("web: session %s: talk %s: %d chunks, %.2f s, rms %.0f, peak %d", self.sid, self.audio_talk, n,
                     self.audio_samples / 16000, (sq / max(1, self.audio_samples)) ** 0.5, peak)
        self.audio_samples = 0
        self._audio_stats = [0, 0.0, 0]
        await asyncio.to_thread(audio.close)

    async def handle_audio(self, pcm: bytes) -> None:
        if self.audio is None or len(pcm) % 2:
            return
        if self.audio_samples + len(pcm) // 2 > MAX_AUDIO_S * 16000:
            return
        self.audio_samples += len(pcm) // 2
        x = np.frombuffer(pcm, dtype="<i2").astype(np.float64)
        self._audio_stats[0] += 1
        self._audio_stats[1] += float(x @ x)
        self._audio_stats[2] = max(self._audio_stats[2], int(np.abs(x).max(initial=0)))
        await asyncio.to_thread(self.audio.write, pcm)

    async def _op_knows(self, msg: Mapping[str, Any]) -> None:
        docs = await asyncio.to_thread(self.hub.bus.concepts)
        concepts = await asyncio.to_thread(_explained, docs)
        plot = None
        if self.demo is not None and self.questions:
            plot = await asyncio.to_thread(_timeline, self.demo, list(self.questions))
        self.send({"type": "knows", "concepts": concepts, "timeline": plot})

    async def _op_replay(self, msg: Mapping[str, Any]) -> None:
        if not self.performance:
            self.send({"type": "notice", "text": "There is no performance to replay: the last one moved nothing."
                       if self.performing_done else "Nothing has been performed in this conversation yet."})
            return
        self.send({"type": "performance", "frames": self.performance, "fresh": False})


def _plain(err: Exception, lead: str) -> str:
    """A failure as a sentence for the page: the peer's own explanation, without its code."""
    message = getattr(err, "message", None) or str(err)
    return f"{lead}: {message}" if message else f"{lead}."


def _demonstration(frames: list[ScenePoses]) -> Any:
    """The recording as a Demonstration, or a sentence saying why it cannot be one."""
    from agent.commands.chat import recorded_binding
    from agent.core.concepts import DemoError
    from sim.capture import frames_to_demonstration

    if not frames:
        return "Nothing was recorded: is the simulator running?"
    try:
        return frames_to_demonstration(frames, recorded_binding(frames), source="browser drag")
    except DemoError as err:
        return f"That demonstration cannot be used: {err}. Press “Show me” and drag a block again."


def _explained(docs: list[dict]) -> list[dict[str, Any]]:
    from agent.core.concepts import Concept, PatternError
    from nlg.replies import explain, words

    out = []
    for doc in docs:
        try:
            concept = Concept.from_json(doc)
        except (PatternError, KeyError, TypeError, ValueError) as err:
            _LOGGER.warning("web: concept %r unreadable: %s", doc.get("name"), err)
            continue
        out.append({"name": concept.name, "parent": concept.parent, "explanation": explain(concept),
                    # what the page shows: the name in words ('next to', not the id 'next_to')
                    "title": words(concept.name), "parent_title": words(concept.parent) if concept.parent else None})
    return out


def _timeline(demo: Any, questions: list[tuple[str, dict]]) -> dict[str, Any] | None:
    from agent.core.concepts import DemoError
    from agent.web.timeline import timeline

    try:
        return timeline(demo, questions)
    except DemoError as err:
        _LOGGER.info("web: no timeline: %s", err)
        return None


# --- the app ---------------------------------------------------------------------------------------

def static_dir() -> str:
    """The page's files, shipped in the package (agent/web/static)."""
    return str(resources.files("agent.web") / "static")


Authenticate = Callable[[Request | WebSocket], "str | None"]
"""The secure profile's check of a request: the user name it authenticates, None to refuse it."""


def create_app(bus_factory: Callable[..., contextlib.AbstractContextManager[WebBus]],
               *, authenticate: Authenticate | None = None) -> Starlette:
    """The Starlette app: the page at /, its files at /static, one WebSocket per tab at /ws.

    `bus_factory(user=..., on_poses=..., on_presence=...)` opens a WebBus speaking as `user` ('' on
    loopback). With `authenticate` every request must name a user it accepts (HTTP Basic), and each
    user's tabs share that user's bus; without, every tab shares one anonymous bus."""
    hubs: dict[str, Hub] = {}
    opening = asyncio.Lock()
    root = static_dir()

    def user_of(conn: Request | WebSocket) -> str | None:
        return "" if authenticate is None else authenticate(conn)

    async def hub_for(user: str) -> Hub:
        async with opening:
            if user not in hubs:
                hubs[user] = await Hub(bus_factory, user).open()
            return hubs[user]

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> Any:
        if authenticate is None:
            await hub_for("")
        try:
            yield
        finally:
            for hub in list(hubs.values()):
                await hub.close()

    refused = {"status_code": 401, "headers": {"WWW-Authenticate": 'Basic realm="showme", charset="UTF-8"'}}

    async def index(request: Request) -> Response:
        if user_of(request) is None:
            return Response("Log in with your showme user name and password.", **refused)
        return FileResponse(f"{root}/index.html", headers={"Cache-Control": "no-store"})

    async def status(request: Request) -> Response:
        user = user_of(request)
        if user is None:
            return Response(**refused)
        hub = await hub_for(user)
        return JSONResponse({**hub.status(), "tabs": len(hub.tabs)})

    async def ws_endpoint(ws: WebSocket) -> None:
        user = user_of(ws)
        if user is None:
            await ws.close(code=4401)
            return
        hub = await hub_for(user)
        await ws.accept()
        tab = hub.resume(ws.query_params.get("resume"))
        if tab is not None:
            tab.attach(ws)
        else:
            tab = Tab(hub, ws)
        hub.tabs.add(tab)
        sender = asyncio.ensure_future(tab.sender())
        tab.send(hub.status())
        if hub.table:
            tab.send({"type": "table", "size": hub.table})
        if hub.history:
            tab.frame(hub.history[-1][1])
        if hub.roles.get("agent") and tab.sid is None:
            asyncio.ensure_future(tab.start())
        try:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    break
                if msg.get("text") is not None:
                    await tab.handle_text(msg["text"])
                elif msg.get("bytes") is not None:
                    await tab.handle_audio(msg["bytes"])
        except WebSocketDisconnect:
            pass
        finally:
            sender.cancel()
            if tab.sid is not None and not tab._closed:
                hub.detach(tab)  # a reload comes back within RESUME_S
            else:
                hub.tabs.discard(tab)
                await tab.close()

    app = Starlette(routes=[Route("/", index), Route("/status", status), WebSocketRoute("/ws", ws_endpoint),
                            Mount("/static", app=StaticFiles(directory=root), name="static")],
                    lifespan=lifespan)
    app.state.hubs = hubs
    return app


class WebServer:
    """uvicorn serving `create_app(...)` on its own thread until the with block ends.

    `port` 0 picks a free one; `url` says where the page is."""

    def __init__(self, bus_factory: Callable[..., contextlib.AbstractContextManager[WebBus]], *,
                 host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, authenticate: Authenticate | None = None,
                 ssl_certfile: str | None = None, ssl_keyfile: str | None = None) -> None:
        import uvicorn

        check_host(host, authenticated=authenticate is not None)
        self.app = create_app(bus_factory, authenticate=authenticate)
        self.host = host
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._socket = socket.socket(family, socket.SOCK_STREAM)
        self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._socket.bind((host, port))
        except OSError as err:
            self._socket.close()
            raise OSError(err.errno, f"cannot serve the page on {host}:{port}: {err.strerror}"
                                     f"{' (another program uses that port; try --port 0)' if port else ''}") from None
        self.port = int(self._socket.getsockname()[1])
        scheme = "https" if ssl_certfile else "http"
        shown = f"[{host}]" if ":" in host else host
        self.url = f"{scheme}://{shown}:{self.port}/"
        config = uvicorn.Config(self.app, log_level="warning", ws="websockets-sansio", lifespan="on",
                                ssl_certfile=ssl_certfile, ssl_keyfile=ssl_keyfile, ws_max_size=1 << 20)
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    def __enter__(self) -> "WebServer":
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [self._socket]},
                                        name="web", daemon=True)
        self._thread.start()
        while not self._server.started:
            if not self._thread.is_alive():
                raise RuntimeError("the web server did not start (see the log above)")
            self._thread.join(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
        self.close()

    def close(self) -> None:
        """Give the port back (also when the server never started)."""
        self._socket.close()


def bus_on(session: Any, keys: Any) -> Callable[..., WebBus]:
    """A bus factory on a zenoh session someone else owns (`showme run --web`, `showme web`): the
    anonymous loopback page's."""
    def factory(*, user: str = "", **callbacks: Any) -> WebBus:
        return WebBus(session, keys, **callbacks)
    return factory


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "Hub", "NotLoopback", "Tab", "WebServer", "check_host", "create_app",
           "basic_auth", "bus_on", "last_performance", "wav_bytes"]
