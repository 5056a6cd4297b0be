"""Reusable zenoh pieces for peers: serving queryables, querying, subscribing, liveliness, errors.

Zenoh callbacks only enqueue (zenoh-python docs/concepts.rst): every query is handled on
one worker thread per `Server`, finalised in a `with query:` block, and a handler's
failure becomes an error reply, never the end of the loop (STYLE.md section 7). Every
declared object is kept and undeclared in `__exit__`.
"""

from __future__ import annotations

import collections
import logging
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import zenoh

from agent import __version__
from agent.bus.keys import Keys
from agent.bus.messages import (
    MAX_BYTES,
    Envelope,
    Error,
    Info,
    MessageError,
    decode,
    decode_error,
    encode,
    encoding_of,
    error_body,
)

_LOGGER = logging.getLogger(__name__)

NO_SESSION = "none"
"""The <sid> of error/<role>/<sid> for an error that belongs to no dialogue session."""


class RemoteError(Exception):
    """A peer answered a query with an error reply (or zenoh did, e.g. on timeout)."""

    def __init__(self, error: Error, key: str = "") -> None:
        super().__init__(f"{key}: {error.code}: {error.message}" if key else f"{error.code}: {error.message}")
        self.code = error.code
        """The error code (docs/api.md), or 'timeout' / 'remote' for zenoh's own errors."""
        self.message = error.message
        """The peer's explanation."""
        self.context = dict(error.context)
        """The peer's details."""


def stop_on_sigterm(stop: threading.Event | None = None) -> threading.Event:
    """An Event that SIGTERM sets (handler installed when called on the main thread): a service's stop."""
    import signal

    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def wait_for_stop(stop: threading.Event) -> None:
    """Block until `stop` is set or Ctrl-C: the main loop of a `showme` service."""
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass


def wait_until(pred: Callable[[], Any], timeout_s: float = 5.0, what: str = "a condition", poll_s: float = 0.005) -> Any:
    """Poll `pred` until it returns something truthy (returned); TimeoutError naming `what` past the deadline."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)


def _bytes(z: zenoh.ZBytes | None) -> bytes:
    return b"" if z is None else z.to_bytes()


def reply_error_of(err: zenoh.ReplyError) -> Error:
    """Our Error value for a zenoh ReplyError: a decoded error body, or zenoh's own text."""
    raw = _bytes(err.payload)
    if str(err.encoding).startswith("application/json"):
        return decode_error(raw)
    text = raw.decode("utf-8", "replace")
    return Error(code="timeout" if text.strip().lower() == "timeout" else "remote", message=text)


# --- serving ---------------------------------------------------------------------------------

@dataclass
class Request:
    """One query as a handler sees it: bytes in, no zenoh object."""

    key: str
    """The key the queryable was declared on."""
    payload: bytes
    """The query's payload, b'' when it had none."""
    parameters: str = ""
    """The selector's parameters, 'a=1;b=2'."""
    attachment: bytes | None = None
    """The query's attachment, if any."""
    max_bytes: int | None = MAX_BYTES
    """Size limit for `message` (None: the limit of the message's type)."""
    envelope: Envelope | None = field(default=None, init=False)
    """The decoded request, once `message` was called."""
    _send: Callable[[Any], None] | None = field(default=None, init=False, repr=False)

    def message(self, *expect: type) -> Envelope:
        """The decoded envelope (MessageError when the payload is not one of `expect`)."""
        if self.envelope is None:
            self.envelope = decode(self.payload, max_bytes=self.max_bytes, expect=expect or None)
        return self.envelope

    def reply_now(self, msg: Any) -> None:
        """Send one reply at once (from inside the handler, e.g. progress from a callback)."""
        if self._send is None:
            raise RuntimeError("reply_now outside the handler")
        self._send(msg)


Handler = Callable[[Request], Any]
"""A handler returns a payload dataclass (one reply) or an iterable of them (replies sent as produced)."""


@dataclass
class _Entry:
    key: str
    handle: Handler
    max_bytes: int
    queryable: Any = None
    thread: threading.Thread | None = None


_STOP = object()

MIN_IDLE_S = 0.001
"""Shortest idle wait an on_idle task may ask for."""


class Server:
    """Queryables served on one worker thread, queries handled in arrival order.

    `on_idle` runs on the worker every `idle_s` seconds without a query (timers that
    must share the worker's thread, e.g. pybullet calls); when it returns a number, the next
    idle wait is that many seconds instead (at least MIN_IDLE_S; a query resets it to idle_s). `call(fn)` runs fn there too;
    `on_start` runs there first (its exception is raised by __enter__), `on_stop` last.
    """

    def __init__(self, session: zenoh.Session, *, source: str | None = None,
                 idle_s: float | None = None, on_idle: Callable[[], float | None] | None = None, name: str = "server",
                 on_start: Callable[[], None] | None = None, on_stop: Callable[[], None] | None = None) -> None:
        self.session = session
        self.on_start = on_start
        self.on_stop = on_stop
        self._started = threading.Event()
        self._start_error: BaseException | None = None
        self.source = source
        self.idle_s = idle_s
        self.on_idle = on_idle
        self.name = name
        self._entries: list[_Entry] = []
        self._work: queue.Queue = queue.Queue()
        self._worker: threading.Thread | None = None
        self._closed = False
        self.n_handled = 0
        """Queries answered so far (replies or error replies)."""

    def add(self, key: str, handle: Handler, *, max_bytes: int = MAX_BYTES, complete: bool = True) -> None:
        """Serve `key` with `handle`; may be called before or after __enter__.

        `complete=False` when several peers serve the key and decide among themselves which one
        answers (dialogue/start with several agents): zenoh then sends a query to all of them
        instead of the nearest one; a handler that returns [] sends no reply."""
        entry = _Entry(key=key, handle=handle, max_bytes=max_bytes)
        entry.queryable = self.session.declare_queryable(key, complete=complete)
        entry.thread = threading.Thread(target=self._forward, args=(entry,), name=f"{self.name}:{key}", daemon=True)
        self._entries.append(entry)
        entry.thread.start()

    def call(self, fn: Callable[[], None]) -> None:
        """Run fn on the worker thread, after the work already queued."""
        self._work.put(("call", fn, None))

    def __enter__(self) -> "Server":
        if self._worker is not None:  # already started (serve_queryable starts it)
            return self
        self._worker = threading.Thread(target=self._run, name=f"{self.name}:worker", daemon=True)
        self._worker.start()
        self._started.wait()
        if self._start_error is not None:
            self._worker.join()
            raise self._start_error
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for entry in self._entries:
            try:
                entry.queryable.undeclare()
            except zenoh.ZError:  # session already closed: nothing left to undeclare
                pass
        for entry in self._entries:
            if entry.thread is not None:
                entry.thread.join(timeout=5)
        self._work.put(_STOP)
        if self._worker is not None:
            self._worker.join(timeout=30)
        while True:  # queries that came after the stop: tell their callers
            try:
                item = self._work.get_nowait()
            except queue.Empty:
                break
            if item is not _STOP and item[0] == "query":
                with item[1] as query:
                    _safe_reply_err(query, error_body("unavailable", f"{self.name} is shutting down", source=self.source))

    def _forward(self, entry: _Entry) -> None:
        # The channel loop ends when the queryable is undeclared.
        for query in entry.queryable:
            self._work.put(("query", query, entry))

    def _run(self) -> None:
        try:
            if self.on_start is not None:
                self.on_start()
        except BaseException as err:  # reported by __enter__ on the caller's thread
            self._start_error = err
            self._started.set()
            return
        self._started.set()
        try:
            self._loop()
        finally:
            if self.on_stop is not None:
                try:
                    self.on_stop()
                except Exception:
                    _LOGGER.exception("%s: stop hook failed", self.name)

    def _loop(self) -> None:
        wait_s = self.idle_s
        while True:
            try:
                item = self._work.get(timeout=wait_s) if wait_s else self._work.get()
            except queue.Empty:
                asked = self._idle()
                wait_s = self.idle_s if asked is None else max(float(asked), MIN_IDLE_S)
                continue
            wait_s = self.idle_s
            if item is _STOP:
                return
            kind, obj, entry = item
            if kind == "call":
                try:
                    obj()
                except Exception:
                    _LOGGER.exception("%s: scheduled call failed", self.name)
                continue
            self._serve_one(obj, entry)

    def _idle(self) -> float | None:
        if self.on_idle is None:
            return None
        try:
            asked = self.on_idle()
        except Exception:
            _LOGGER.exception("%s: idle task failed", self.name)
            return None
        return asked if isinstance(asked, (int, float)) else None

    def _serve_one(self, query: zenoh.Query, entry: _Entry) -> None:
        with query:  # always finalised, or the caller waits until its timeout
            request = Request(key=entry.key, payload=_bytes(query.payload), parameters=str(query.parameters),
                              attachment=None if query.attachment is None else query.attachment.to_bytes(),
                              max_bytes=entry.max_bytes)
            request._send = lambda msg: self._reply(query, entry.key, request, msg)
            try:
                result = entry.handle(request)
                replies = [result] if not _is_stream(result) else result
                for msg in replies:
                    self._reply(query, entry.key, request, msg)
            except MessageError as err:  # bad input: tell the caller why
                _LOGGER.info("%s: %s refused: %s", self.name, entry.key, err)
                _safe_reply_err(query, self._error(request, err.code, err.message, {"key": entry.key, **err.context}))
            except Exception as err:  # our bug: log, answer, keep serving
                _LOGGER.exception("while handling %s", entry.key)
                _safe_reply_err(query, self._error(request, "internal", f"{type(err).__name__}: {err}", {"key": entry.key}))
            finally:
                request._send = None
                self.n_handled += 1

    def _error(self, request: Request, code: str, message: str, context: Mapping[str, Any]) -> bytes:
        env = request.envelope
        try:
            return error_body(code, message, context, reply_to=env.id if env else None,
                              session_id=env.session_id if env else None, source=self.source)
        except MessageError:  # context not JSON-able
            return error_body(code, message, {}, source=self.source)

    def _reply(self, query: zenoh.Query, key: str, request: Request, msg: Any) -> None:
        env = request.envelope
        body = encode(msg, reply_to=env.id if env else None, session_id=env.session_id if env else None,
                      turn=env.turn if env else None, source=self.source)
        query.reply(key, body, encoding=encoding_of(msg.TYPE))


def _is_stream(result: Any) -> bool:
    return isinstance(result, Iterator) or isinstance(result, (list, tuple))


def _safe_reply_err(query: zenoh.Query, body: bytes) -> None:
    try:
        query.reply_err(body, encoding=encoding_of(Error.TYPE))
    except zenoh.ZError as err:  # the caller gave up (timeout) or the session closed
        _LOGGER.warning("could not send an error reply: %s", err)


def serve_queryable(session: zenoh.Session, key: str, handle: Handler, *, source: str | None = None,
                    max_bytes: int = MAX_BYTES) -> Server:
    """A started Server for one key; use as `with serve_queryable(...) as server:` or close() it."""
    server = Server(session, source=source, name=key)
    server.__enter__()
    server.add(key, handle, max_bytes=max_bytes)
    return server


# --- publishing --------------------------------------------------------------------------------

RELIABLE = zenoh.CongestionControl.BLOCK
"""Congestion control of every message whose loss breaks a protocol (dialogue turns and inputs,
transcripts, errors, demonstrations, audio streams' start/chunk/stop): zenoh's default, DROP,
drops a put when the transmission queue is full, which a loaded machine reaches with a burst of
audio chunks. Pose frames (scene/poses) keep DROP: a stream where the next frame replaces a lost one."""


def publish(session: zenoh.Session, key: str, msg: Any, *, attachment: bytes | None = None, **envelope: Any) -> None:
    """Put one message on `key` with its encoding (never dropped: RELIABLE); envelope fields as in messages.encode."""
    session.put(key, encode(msg, **envelope), encoding=encoding_of(msg.TYPE), attachment=attachment,
                congestion_control=RELIABLE)


def publish_error(session: zenoh.Session, keys: Keys, role: str, sid: str | None, code: str, message: str,
                  context: Mapping[str, Any] | None = None, *, source: str | None = None,
                  reply_to: str | None = None) -> None:
    """Publish an Error on error/<role>/<sid> (sid None: NO_SESSION) and log it; `reply_to`: the id
    of the message it is about."""
    _LOGGER.warning("error/%s/%s: %s: %s", role, sid or NO_SESSION, code, message)
    session.put(keys.error(role, sid or NO_SESSION),
                error_body(code, message, context, session_id=sid, source=source, reply_to=reply_to),
                encoding=encoding_of(Error.TYPE), congestion_control=RELIABLE)


def declare_alive(session: zenoh.Session, keys: Keys, role: str, instance: str) -> zenoh.LivelinessToken:
    """The liveliness token alive/<role>/<instance>; keep it, undeclare it on exit."""
    return session.liveliness().declare_token(keys.alive(role, instance))


def alive_peers(session: zenoh.Session, keys: Keys, timeout_s: float = 2.0) -> list[tuple[str, str]]:
    """(role, instance) of every liveliness token of the API present now."""
    out = []
    for reply in session.liveliness().get(keys.alive_all(), timeout=timeout_s):
        if reply.ok is not None:
            try:
                name, ids = keys.parse(str(reply.ok.key_expr))
            except KeyError:
                continue
            if name == "alive":
                out.append((ids["role"], ids["instance"]))
    return sorted(out)


# --- querying ------------------------------------------------------------------------------------

class Caller:
    """A querier for one key that waits for a matching queryable before it sends (STYLE.md section 8)."""

    def __init__(self, session: zenoh.Session, key: str, *, timeout_s: float = 10.0, match_timeout_s: float = 5.0,
                 source: str | None = None, max_bytes: int | None = None) -> None:
        self.session = session
        self.key = key
        self.timeout_s = timeout_s
        self.match_timeout_s = match_timeout_s
        self.source = source
        self.max_bytes = max_bytes
        self._querier: zenoh.Querier | None = None

    def __enter__(self) -> "Caller":
        # No consolidation: a stream of replies on one key (sim/execute progress) must all arrive.
        self._querier = self.session.declare_querier(self.key, timeout=self.timeout_s,
                                                     consolidation=zenoh.ConsolidationMode.NONE)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._querier is not None:
            try:
                self._querier.undeclare()
            except zenoh.ZError:
                pass
            self._querier = None

    def wait_matching(self) -> None:
        querier = self._querier
        if querier is None:
            raise RuntimeError("Caller used outside its with block")
        # matching_status is an object (always truthy): read .matching
        wait_until(lambda: querier.matching_status.matching, self.match_timeout_s, f"a queryable on {self.key}")

    def stream(self, msg: Any = None, *, payload: bytes | None = None, session_id: str | None = None,
               turn: int | None = None, attachment: bytes | None = None) -> Iterator[Envelope]:
        """Send one query and yield each reply as it arrives; RemoteError on an error reply."""
        self.wait_matching()
        kwargs: dict[str, Any] = {}
        if msg is not None:
            kwargs["payload"] = encode(msg, session_id=session_id, turn=turn, source=self.source)
            kwargs["encoding"] = encoding_of(msg.TYPE)
        elif payload is not None:
            kwargs["payload"] = payload
        if attachment is not None:
            kwargs["attachment"] = attachment
        for reply in self._querier.get(**kwargs):
            if reply.ok is not None:
                yield decode(_bytes(reply.ok.payload), max_bytes=self.max_bytes)
            else:
                raise RemoteError(reply_error_of(reply.err), self.key)

    def call(self, msg: Any = None, **kwargs: Any) -> list[Envelope]:
        """All replies of one query, in order."""
        return list(self.stream(msg, **kwargs))


def request(session: zenoh.Session, key: str, msg: Any = None, *, timeout_s: float = 10.0,
            match_timeout_s: float = 5.0, max_bytes: int | None = None, **kwargs: Any) -> list[Envelope]:
    """One query with a fresh Caller: every reply, in order; RemoteError on an error reply."""
    with Caller(session, key, timeout_s=timeout_s, match_timeout_s=match_timeout_s, max_bytes=max_bytes) as caller:
        return caller.call(msg, **kwargs)


# --- subscribing ---------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Received:
    """One publication, as bytes."""

    key: str
    """The concrete key it was published on."""
    payload: bytes
    """Its payload."""
    attachment: bytes | None
    """Its attachment, if any."""
    t_mono: float
    """time.monotonic() when it was received."""

    def message(self, *expect: type, max_bytes: int | None = MAX_BYTES) -> Envelope:
        return decode(self.payload, max_bytes=max_bytes, expect=expect or None)


class Inbox:
    """A subscriber whose callback only enqueues; `get` takes the oldest publication.

    Bounded (`maxlen`): when full the oldest is dropped and counted in `n_dropped`.
    """

    def __init__(self, session: zenoh.Session, key: str, *, maxlen: int = 10000) -> None:
        self.session = session
        self.key = key
        self._items: collections.deque[Received] = collections.deque(maxlen=maxlen)
        self._cond = threading.Condition()
        self._subscriber: Any = None
        self.n_received = 0
        """Publications received so far."""
        self.n_dropped = 0
        """Publications dropped because the inbox was full."""

    def _on_sample(self, sample: zenoh.Sample) -> None:
        item = Received(key=str(sample.key_expr), payload=sample.payload.to_bytes(),
                        attachment=None if sample.attachment is None else sample.attachment.to_bytes(),
                        t_mono=time.monotonic())
        with self._cond:
            if len(self._items) == self._items.maxlen:
                self.n_dropped += 1
            self._items.append(item)
            self.n_received += 1
            self._cond.notify_all()

    def __enter__(self) -> "Inbox":
        self._subscriber = self.session.declare_subscriber(self.key, self._on_sample)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._subscriber is not None:
            try:
                self._subscriber.undeclare()
            except zenoh.ZError:
                pass
            self._subscriber = None

    def get(self, timeout_s: float | None = None) -> Received | None:
        """The oldest publication, waiting up to timeout_s (None: forever); None on timeout."""
        with self._cond:
            if not self._cond.wait_for(lambda: self._items, timeout=timeout_s):
                return None
            return self._items.popleft()

    def drain(self) -> list[Received]:
        """Every publication waiting now."""
        with self._cond:
            out = list(self._items)
            self._items.clear()
            return out

    def wait_for(self, pred: Callable[[Received], bool], timeout_s: float = 5.0, what: str = "a publication") -> Received:
        """The first publication satisfying pred (others are consumed); TimeoutError past the deadline."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            item = self.get(max(left, 0.0)) if left > 0 else None
            if item is None:
                raise TimeoutError(f"timed out after {timeout_s:g} s waiting for {what} on {self.key}")
            if pred(item):
                return item


# --- a peer ---------------------------------------------------------------------------------------

class Node:
    """One peer's presence: its liveliness token, its info queryable and a Server for its queryables."""

    def __init__(self, session: zenoh.Session, keys: Keys, role: str, instance: str, *,
                 capabilities: Iterable[str] = (), models: Mapping[str, str] | None = None,
                 idle_s: float | None = None, on_idle: Callable[[], float | None] | None = None,
                 on_start: Callable[[], None] | None = None, on_stop: Callable[[], None] | None = None) -> None:
        self.session = session
        self.keys = keys
        self.role = role
        self.instance = instance
        self.source = f"{role}/{instance}"
        self.info = Info(version=__version__, role=role, capabilities=tuple(capabilities), models=dict(models or {}))
        self.server = Server(session, source=self.source, idle_s=idle_s, on_idle=on_idle, name=self.source,
                             on_start=on_start, on_stop=on_stop)
        self._token: zenoh.LivelinessToken | None = None

    def __enter__(self) -> "Node":
        self.server.__enter__()
        self.server.add(self.keys.info(self.role, self.instance), lambda request: self.info)
        return self

    def declare_alive(self) -> None:
        """Declare the liveliness token (call once the peer's queryables are declared)."""
        if self._token is None:
            self._token = declare_alive(self.session, self.keys, self.role, self.instance)

    def __exit__(self, *exc: object) -> None:
        if self._token is not None:
            try:
                self._token.undeclare()
            except zenoh.ZError:
                pass
            self._token = None
        self.server.close()

    def publish(self, key: str, msg: Any, **kwargs: Any) -> None:
        publish(self.session, key, msg, source=self.source, **kwargs)

    def publish_error(self, sid: str | None, code: str, message: str, context: Mapping[str, Any] | None = None,
                      reply_to: str | None = None) -> None:
        publish_error(self.session, self.keys, self.role, sid, code, message, context, source=self.source,
                      reply_to=reply_to)
