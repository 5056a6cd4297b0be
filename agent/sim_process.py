"""The service's simulator peer in a process of its own (issue 11: one session's physics never
slows another's text turns).

pybullet's calls hold the interpreter lock, and a performance is thousands of physics steps with
a pose frame published after each few: run in the agent's process (sim.peer.SimPeer on the
agent's session), they make every other session's text turns wait for the lock (bench/service.py
measured p95 of text turns 250 ms while one session performed, 20 ms with the physics elsewhere).
`SimProcess` runs the same SimPeer in a child (`python -m agent.sim_process`), a zenoh client of
the agent's own session (or of the router the agent is a client of), so every client on the bus
sees the simulator as before: sim/reset, sim/state, sim/execute, sim/drag, scene/poses and
alive/sim/<instance>. Peers do not route for each other, but a peer routes for its clients:
that is why the child connects in client mode.

The child reads its settings as one JSON line on stdin and then waits for stdin's end: when the
agent goes, even by kill -9, the pipe closes and the child closes its world and leaves. A child
that dies while the agent runs is started again (the performance it was in fails with the
simulator's timeout and the session says it could not do it)."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import zenoh

from agent.children import StopDeadline, child_env, own_group

_LOGGER = logging.getLogger(__name__)

NICE = 0
"""How much the child lowers its priority (os.nice): not at all, as the performing child
(agent.perform_worker). A nice level is machine-wide: on a loaded machine a niced child yields to
every other process, not only to the agent's, and every performance waits for its physics (so does
a person dragging a block on the page). At nice 5 under load 7.9-9 on 2 cores the physics of a
performance took 1.70 and 2.35 times as long in two runs (median of per-scene ratios, 10 scenes
each; bench/sim_nice.py), whole performances 1.43 and 1.82 times, and the service's
performances 1.22 times (bench/service.py --compare-nice 0,5), while the other sessions' text
turns were no faster (p95 while one performs 109 ms at nice 0, 90 ms at nice 5, with the quiet
phase, where the simulator is idle, differing as much: 45 and 32 ms). Text turns run in the
agent's process: the child's physics does not hold their interpreter lock."""

READY_TIMEOUT_S = 120.0
"""How long `start` waits for the child's ready line (a loaded machine imports pybullet slowly)."""

RESTART_AFTER_S = 2.0
"""A child that died is started again after this pause (not in a tight loop when it cannot start)."""

STOP_TIMEOUT_S = 30.0
"""How long `close` waits for the child to close its world and leave before it kills it."""


def _loopback(endpoint: str) -> str:
    """An endpoint a process on this machine can connect to: 0.0.0.0 / [::] become 127.0.0.1."""
    for anywhere in ("0.0.0.0", "[::]"):
        endpoint = endpoint.replace(f"/{anywhere}:", "/127.0.0.1:")
    return endpoint


def child_settings(config: zenoh.Config, *, keys_root: str, scene: Mapping[str, Any] | None,
                   instance: str | None, config_file: str | None = None, nice: int = NICE) -> dict[str, Any]:
    """What the child needs to join the agent's bus: client mode on the agent's first listen
    endpoint (one on 127.0.0.1 with a free port is added to `config` when it listens on none), or
    on the routers the agent connects to when the agent is itself a client. `config_file`: a zenoh
    JSON5 file for the child (the secure profile's sim.json5: its TLS and login). `nice`: how much
    the child lowers its priority (os.nice; bench/sim_nice.py compares levels)."""
    from agent.bus.config import endpoints, free_port

    mode = json.loads(config.get_json("mode") or '"peer"') or "peer"
    if mode == "client":
        connect = endpoints(config, "connect")
    else:
        listen = endpoints(config, "listen")
        if not listen:
            listen = [f"tcp/127.0.0.1:{free_port()}"]
            config.insert_json5("listen/endpoints", json.dumps(listen))
        connect = [_loopback(listen[0])]
    return {"connect": connect, "key_root": keys_root, "scene": None if scene is None else dict(scene),
            "instance": instance, "config_file": config_file, "nice": nice}


class SimProcess:
    """A sim peer (sim.peer.SimPeer) in a child process, started again when it dies."""

    def __init__(self, settings: Mapping[str, Any], ready_timeout_s: float = READY_TIMEOUT_S) -> None:
        self.settings = dict(settings)
        self.ready_timeout_s = ready_timeout_s
        self.n_started = 0
        """Child processes started so far (1 unless one died)."""
        self.ready: dict[str, Any] | None = None
        """The child's ready line ({"ready": "sim/<instance>", ...}) once it serves."""
        self._proc: subprocess.Popen[str] | None = None
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._watcher: threading.Thread | None = None
        self._stop = StopDeadline(STOP_TIMEOUT_S)

    @property
    def pid(self) -> int | None:
        """The child's process id (None before `start`)."""
        return None if self._proc is None else self._proc.pid

    def _spawn(self) -> subprocess.Popen[str]:
        proc = subprocess.Popen([sys.executable, "-m", "agent.sim_process"], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, env=child_env(PYTHONUNBUFFERED="1"), text=True,  # stderr: the service's
                                **own_group())
        assert proc.stdin is not None
        proc.stdin.write(json.dumps(self.settings) + "\n")
        proc.stdin.flush()
        self.n_started += 1
        return proc

    def _await_ready(self, proc: subprocess.Popen[str]) -> dict[str, Any]:
        got: list[str] = []
        reader = threading.Thread(target=lambda: got.append(proc.stdout.readline()), daemon=True)  # type: ignore[union-attr]
        reader.start()
        reader.join(self.ready_timeout_s)
        if not got or not got[0]:
            proc.kill()
            proc.wait(10)
            raise RuntimeError(f"the simulator process did not start within {self.ready_timeout_s:g} s"
                               if not got else f"the simulator process ended with status {proc.returncode}")
        return json.loads(got[0])

    def launch(self) -> "SimProcess":
        """Start the child without waiting for it (`wait_ready` then): it imports pybullet meanwhile."""
        with self._lock:
            if self._proc is None:
                self._closing.clear()
                self._stop.clear()
                self._proc = self._spawn()
        return self

    def wait_ready(self) -> "SimProcess":
        """Wait until the launched child serves (RuntimeError when it cannot); then watch it."""
        with self._lock:
            assert self._proc is not None, "launch first"
            if self.ready is None:
                self.ready = self._await_ready(self._proc)
        if self._watcher is None:
            self._watcher = threading.Thread(target=self._watch, name="sim-process", daemon=True)
            self._watcher.start()
        return self

    def start(self) -> "SimProcess":
        """Start the child and wait until it serves (RuntimeError when it cannot)."""
        return self.launch().wait_ready()

    def _watch(self) -> None:
        while not self._closing.is_set():
            proc = self._proc
            if proc is None or proc.poll() is None:
                self._closing.wait(0.5)
                continue
            _LOGGER.error("the simulator process ended (status %s): starting another", proc.returncode)
            if self._closing.wait(RESTART_AFTER_S):
                return
            try:
                with self._lock:
                    if self._closing.is_set():
                        return
                    self.ready = None
                    self._proc = self._spawn()
                    self.ready = self._await_ready(self._proc)
            except (OSError, RuntimeError) as err:
                _LOGGER.error("the simulator process could not start again: %s", err)

    def begin_close(self, deadline: float | None = None) -> None:
        """Ask the child to stop and return at once: close its stdin (it closes its world and its
        session and leaves); `close` then waits for it until `deadline` (a time.monotonic(); default
        STOP_TIMEOUT_S from now). No child starts again after this."""
        if not self._stop.begin(deadline):
            return
        self._closing.set()
        proc = self._proc  # not under the lock: the watcher may hold it, waiting for a new child's ready line
        try:
            if proc is not None and proc.stdin is not None:
                proc.stdin.close()
        except (OSError, ValueError):
            pass

    def close(self) -> None:
        """Stop the child (begin_close, if not yet) and wait until it has left; it is killed past the deadline."""
        self.begin_close()
        if self._watcher is not None:
            self._watcher.join(self._stop.left_s())
        self._watcher = None
        with self._lock:
            proc, self._proc, self.ready = self._proc, None, None
        if proc is None:
            return
        try:
            if proc.stdin is not None:
                proc.stdin.close()  # a child the watcher started meanwhile
        except (OSError, ValueError):
            pass
        self._stop.wait_or_kill(proc, "the simulator process")
        if proc.stdout is not None:
            proc.stdout.close()

    def __enter__(self) -> "SimProcess":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m agent.sim_process`: the child's side. Settings on stdin's first line; serves
    until stdin ends (the agent closed it or is gone)."""
    # Ctrl-C in a terminal reaches the whole process group: the agent decides when this child ends
    # (it closes stdin, at the same time as it tells its other children), so the child does not
    # leave on its own first (and is not started again by the agent's watcher meanwhile).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s sim-process %(name)s: %(message)s")
    settings = json.loads(sys.stdin.readline() or "null")
    if not isinstance(settings, dict):
        return 2
    if settings.get("nice", NICE):
        try:
            os.nice(int(settings.get("nice", NICE)))
        except OSError as err:  # not allowed here: the same priority as the agent
            _LOGGER.warning("cannot lower the simulator process's priority: %s", err)
    from agent.bus.config import loopback_config
    from agent.bus.keys import Keys
    from sim.peer import run_sim
    from sim.world import c_stdout_to_stderr

    c_stdout_to_stderr()  # pybullet's C prints must not fill the pipe the agent reads the ready line from

    stop = threading.Event()

    def until_stdin_ends() -> None:
        while sys.stdin.readline():
            pass
        stop.set()

    threading.Thread(target=until_stdin_ends, name="stdin", daemon=True).start()
    config = loopback_config(connect=settings["connect"], mode="client", config_file=settings.get("config_file"))

    def ready(peer: Any) -> None:
        print(json.dumps({"ready": peer.node.source, "pid": os.getpid()}), flush=True)

    started = time.monotonic()
    code = run_sim(config, Keys(settings["key_root"]), scene=settings.get("scene"), instance=settings.get("instance"),
                   ready=ready, stop=stop)
    _LOGGER.debug("simulator process served %.1f s", time.monotonic() - started)
    return code


if __name__ == "__main__":
    sys.exit(main())
