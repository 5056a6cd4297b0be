"""Composition root of the service: one zenoh session, the concept store, the parser, the
agent node, and (by default) the simulator peer in-process. `open_agent` builds and wires
them and closes them in reverse order."""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from agent.bus.keys import Keys, default_instance
from agent.bus.node import RemoteError
from agent.node import DEFAULT_TIMEOUT_S, AgentNode
from agent.store import ConceptStore
from sim.scene import Scene, scene_from_json

_LOGGER = logging.getLogger(__name__)

DEFAULT_STORE = "~/.local/share/showme/concepts.db"
"""Where concepts are kept unless --store says otherwise (SHOWME_STORE overrides it too)."""

CHAT_SCENE: Mapping[str, Any] = {
    "schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": 0.05,
    "objects": [{"id": "red", "colour": "red", "position": [0.0, -0.1]},
                {"id": "green", "colour": "green", "position": [0.0, 0.0]},
                {"id": "blue", "colour": "blue", "position": [0.3, 0.2]}],
}
"""The scene a conversation starts in: the paper's red and green blocks (red two blocks south
of green, so typed moves around green keep the distance) and a blue one to talk about."""


def locked(fn: Any) -> Any:
    """`fn` behind a lock: one caller at a time (spaCy's pipeline is not meant for concurrent calls)."""
    import threading

    lock = threading.Lock()

    def call(*args: Any, **kwargs: Any) -> Any:
        with lock:
            return fn(*args, **kwargs)

    return call


def default_store_path() -> Path:
    return Path(os.environ.get("SHOWME_STORE") or DEFAULT_STORE).expanduser()


@dataclass
class AgentApp:
    """The running pieces, for callers that need them (tests, chat)."""

    session: zenoh.Session
    """The process's one zenoh session."""
    keys: Keys
    """Key expressions in use."""
    store: ConceptStore
    """The concept store shared by every conversation."""
    agent: AgentNode
    """The dialogue service."""
    sim: Any = None
    """The simulator peer: in this process (sim.peer.SimPeer) or in a child (agent.sim_process.SimProcess), or None."""
    can_perform: bool = False
    """Whether a performer (agent.perform) is wired in."""
    voice: Any = None
    """The speech adapter (agent.voice.VoiceNode: asr and tts peers), or None."""
    performer: Any = None
    """The WorldPerformer the agent performs with (its `last` result), or None."""
    web: Any = None
    """The browser page's server (agent.web.server.WebServer) when `showme run --web` serves it, or None."""


class WorldPerformer:
    """agent.perform.perform bound to a pybullet world of its own.

    A World is confined to the thread that opened it. With `own_thread` (the service: sessions
    perform from the threads of their lanes) the world lives on a thread of its own and every
    performance runs there; without it, the world is opened on first use on the caller's thread,
    and `close` must run there too."""

    def __init__(self, perform_fn: Any, rng: np.random.Generator, *, own_thread: bool = False) -> None:
        self.perform_fn = perform_fn
        self.rng = rng
        self._world: Any = None
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="world") if own_thread else None
        self.last: Any = None
        """The latest PerformResult (what the agent just did: plan, execution, check)."""

    def __call__(self, concept: Any, scene: Any, binding: Any) -> Any:
        if self._thread is not None:
            return self._thread.submit(self._perform, concept, scene, binding).result()
        return self._perform(concept, scene, binding)

    def _perform(self, concept: Any, scene: Any, binding: Any) -> Any:
        if self._world is None:
            from sim.world import World

            self._world = World().__enter__()
        self.last = self.perform_fn(concept, scene, binding, self._world, self.rng)
        return self.last

    def _close_world(self) -> None:
        if self._world is not None:
            world, self._world = self._world, None
            world.__exit__(None, None, None)

    def close(self) -> None:
        if self._thread is not None:
            self._thread.submit(self._close_world).result()
            self._thread.shutdown()
        else:
            self._close_world()


class BusPerformer:
    """agent.perform.perform executed by the sim peer on the bus (sim/remote.py), so the
    performance happens in the simulator every client sees; a local World when no sim
    peer answers."""

    def __init__(self, perform_fn: Any, rng: np.random.Generator, session: zenoh.Session, keys: Keys) -> None:
        self.perform_fn = perform_fn
        self.rng = rng
        self.session = session
        self.keys = keys
        self.local = WorldPerformer(perform_fn, rng, own_thread=True)
        self.last: Any = None
        """The latest PerformResult (what the agent just did: plan, execution, check)."""

    reports_progress = True
    """__call__ takes on_progress (sim.progress of each step, as the sim peer starts it)."""

    def __call__(self, concept: Any, scene: Any, binding: Any, on_progress: Any = None) -> Any:
        from sim.remote import RemoteWorld

        try:
            world = RemoteWorld(self.session, self.keys, on_progress=on_progress)
            world.reset(scene)
        except (TimeoutError, RemoteError) as err:
            _LOGGER.warning("no simulator on the bus (%s): performing in a local world", err)
            self.last = self.local(concept, scene, binding)
            return self.last
        self.last = self.perform_fn(concept, scene, binding, world, self.rng)
        return self.last

    def close(self) -> None:
        self.local.close()


def process_performer(seed: int, session: zenoh.Session | None, keys: Keys) -> Any:
    """agent.perform_worker.ProcessPerformer: planning and checking in a child process; with a
    `session`, executed by the sim peer on the bus (a world of the child's own when none answers)."""
    from agent.perform_worker import ProcessPerformer

    def world_for(scene: Scene, on_progress: Any) -> Any:
        from sim.remote import RemoteWorld

        try:
            world = RemoteWorld(session, keys, on_progress=on_progress)
            world.reset(scene)
            return world
        except (TimeoutError, RemoteError) as err:
            _LOGGER.warning("no simulator on the bus (%s): performing in a local world", err)
            return None

    return ProcessPerformer(seed, world_for if session is not None else None)


def make_performer(rng: np.random.Generator) -> WorldPerformer | None:
    """The performer, or None while agent.perform does not exist (the agent then says
    honestly that it cannot perform)."""
    try:
        from agent import perform as perform_mod
    except ModuleNotFoundError as err:
        if err.name != "agent.perform":
            raise
        _LOGGER.warning("agent.perform is not available: the agent will learn but not perform")
        return None
    return WorldPerformer(perform_mod.perform, rng, own_thread=True)


CHILDREN_STOP_S = 30.0
"""How long the service's child processes (simulator, performer) are given to leave together
when it stops, before they are killed."""


def start_interruptible(cmd: list[str], **popen: Any) -> subprocess.Popen:
    """Start `cmd` in a session (process group) of its own with Ctrl-C's default disposition, as
    from a terminal: a program started in the background by a script (`cmd &`) ignores SIGINT,
    and a child keeps an ignored SIGINT ignored, so a Ctrl-C sent to the group would be lost
    (tests/test_trial_cli.py and bench/shutdown.py send it one). Main thread only."""
    ignored = signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    if ignored:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return subprocess.Popen(cmd, start_new_session=True, **popen)
    finally:
        if ignored:
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def stop_children(children: list[Any], timeout_s: float = CHILDREN_STOP_S) -> None:
    """Ask every child process to stop now, with one deadline for all of them; their `close`
    waits for them afterwards (the service's shutdown takes as long as the slowest, not the sum)."""
    deadline = time.monotonic() + timeout_s
    for child in children:
        child.begin_close(deadline)


@contextlib.contextmanager
def open_agent(config: zenoh.Config, keys: Keys | None = None, *, store_path: str | os.PathLike[str] | None = None,
               with_sim: bool = True, perform: bool = True, timeout_s: float = DEFAULT_TIMEOUT_S,
               scene: Mapping[str, Any] | None = None, instance: str | None = None,
               seed: int = 0, voice: bool = False, vosk_model: str | os.PathLike[str] | None = None,
               speak: bool = True, may_teach: Callable[[str | None, bool], bool] | None = None,
               perform_process: bool = False, sim_process: bool | Mapping[str, Any] = False) -> Iterator[AgentApp]:
    """The whole service on one zenoh session, until the with block ends.

    `perform_process`: plan and check performances in a child process (agent.perform_worker), so
    that a performance does not hold up other sessions' text turns (`showme run` does).
    `sim_process`: with `with_sim`, run the simulator peer in a child process (agent.sim_process, a
    zenoh client of this session), so that its physics does not hold up other sessions' text turns
    either (`showme run` does); a mapping gives the child's options ({"config_file": a zenoh JSON5
    file for it, the secure profile's sim.json5}).

    `voice`: also the speech adapter (agent.voice: Vosk in its child process on `vosk_model`,
    and, with `speak`, the tts peer speaking every turn)."""
    from nlu.parse import Parser

    keys = keys or Keys()
    scene_doc = dict(scene or CHAT_SCENE)
    base_scene: Scene = scene_from_json(scene_doc)
    path = Path(store_path).expanduser() if store_path is not None else default_store_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    with contextlib.ExitStack() as stack:
        store = stack.enter_context(ConceptStore(path, exclusive=True))
        sim_child = None
        if with_sim and sim_process:
            from agent.sim_process import SimProcess, child_settings

            options = dict(sim_process) if isinstance(sim_process, Mapping) else {}
            instance = instance or default_instance()  # alive/sim/<instance> as when the peer ran in here
            sim_child = SimProcess(child_settings(config, keys_root=keys.root, scene=scene_doc, instance=instance,
                                                  config_file=options.get("config_file"),
                                                  **({"nice": options["nice"]} if "nice" in options else {})))
        session = stack.enter_context(zenoh.open(config))
        if sim_child is not None:  # launched now (it connects to this session): it imports pybullet while spaCy loads
            stack.callback(sim_child.close)
            sim_child.launch()
        parser = stack.enter_context(Parser())
        parse = locked(parser.parse)  # the agent's and the voice adapter's threads share one spaCy pipeline
        performer = make_performer(rng) if perform else None
        if performer is not None and perform_process:
            performer = process_performer(seed, session if with_sim else None, keys).start()
        elif performer is not None and with_sim:
            performer = BusPerformer(performer.perform_fn, rng, session, keys)
        sim = None
        if sim_child is not None:
            sim = sim_child.wait_ready()
        elif with_sim:
            from sim.peer import SimPeer
            from sim.world import World

            # the peer opens its World on its own worker thread
            sim = stack.enter_context(SimPeer(session, World(), keys, scene=scene_doc, instance=instance))
        agent = stack.enter_context(AgentNode(session, keys, store=store, parse=parse,
                                              scene_factory=lambda: base_scene, performer=performer,
                                              instance=instance, timeout_s=timeout_s,
                                              models={"nlu": parser.model}, may_teach=may_teach,
                                              on_stop=performer.close if performer is not None else None))
        voice_node = None
        if voice:
            from agent.voice import VoiceNode, agent_context
            from nlg.tts import Speaker
            from nlu.asr import Recognizer

            recognizer = stack.enter_context(Recognizer(vosk_model))
            speaker = stack.enter_context(Speaker()) if speak else None
            voice_node = stack.enter_context(VoiceNode(session, keys, recognizer=recognizer, speaker=speaker,
                                                       instance=agent.instance, parse=parse,
                                                       context=agent_context(agent, base_scene)))
        # Closing runs backwards from here: first every child process is told to stop, all at once,
        # then each close waits for its child against that one deadline (they leave in parallel).
        stack.callback(stop_children, [c for c in (performer, sim_child) if hasattr(c, "begin_close")])
        yield AgentApp(session=session, keys=keys, store=store, agent=agent, sim=sim,
                       can_perform=performer is not None, voice=voice_node, performer=performer)


@contextlib.contextmanager
def embedded(*, timeout_s: float | None = None, **service: Any) -> Iterator[Any]:
    """An agent.client.Client of the whole service run in this process (`open_agent`'s keywords:
    config, keys, store_path, with_sim, perform, scene, voice...); `client.app` is the AgentApp."""
    from agent.bus.config import loopback_config
    from agent.client import DEFAULT_TIMEOUT_S, Client

    with open_agent(service.pop("config", None) or loopback_config(), **service) as app:
        client = Client(app.session, app.keys, timeout_s=DEFAULT_TIMEOUT_S if timeout_s is None else timeout_s)
        client.app = app
        yield client
