"""Performances in a process of their own (issue 11: one session's planning never slows another's
text turns).

Planning and checking a performance (agent.perform.perform) is seconds of Python and numpy that
holds the interpreter lock: run in the agent's process, it makes every other session's text
turns wait for the lock. `ProcessPerformer` runs it in a child process
(`python -m agent.perform_worker`, pickled messages on a socket pair). The child never touches the bus: the world's three calls (reset, state, execute) come
back over the pipe and run here, on the sim peer the clients see (sim.remote.RemoteWorld, with
its progress) -- or, when no sim peer answers, the child performs in a pybullet world of its
own. A child that dies is started again for the next performance; the one it was doing fails
with a RuntimeError (the session tells the person it could not do it)."""

from __future__ import annotations

import logging
import pickle
import socket
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from agent.children import StopDeadline, child_env, own_group

_LOGGER = logging.getLogger(__name__)

# The child runs at the agent's own priority, not below it (it ran at nice 10): a nice level is
# machine-wide, so on a loaded machine the niced child yielded to every other process, not only to
# the agent's text turns, and got a few percent of a core. Its search is budgeted in CPU seconds
# but capped in wall-clock seconds (agent.perform.TIME_BUDGET_S, WAIT_CAP): starved, it gave up
# after 10 s with 0.2-0.3 CPU s spent, "I looked for 10 seconds and did not move anything"
# (tests/test_service.py::test_one_performs_while_the_others_chat under load). Text turns no
# longer wait for it anyway: they run in another process, free of its interpreter lock.

PERFORM_TIMEOUT_S = 600.0
"""A performance that has not finished after this long is given up (the child is restarted)."""

STOP_TIMEOUT_S = 10.0
"""How long `close` waits for the child to leave before it kills it."""


def _sendable(err: BaseException) -> BaseException:
    """The exception itself when it pickles, else a RuntimeError that says what it was."""
    try:
        pickle.loads(pickle.dumps(err))
        return err
    except Exception:
        return RuntimeError(f"{type(err).__name__}: {err}")


class _WorldOverPipe:
    """The parent's world, used like sim.world.World / RemoteWorld by agent.perform in the child."""

    def __init__(self, conn: Any) -> None:
        self._conn = conn

    def _call(self, name: str, *args: Any) -> Any:
        self._conn.send(("call", name, args))
        kind, value = self._conn.recv()
        if kind == "err":
            raise value
        return value

    def reset(self, scene: Any) -> None:
        self._call("reset", scene)

    def state(self) -> Any:
        return self._call("state")

    def execute(self, steps: Any) -> Any:
        return self._call("execute", list(steps))


def _serve(conn: Any, seed: int) -> None:
    """The child: perform what the parent sends until it says stop or goes away."""
    import numpy as np

    from agent import perform as perform_mod

    rng = np.random.default_rng(seed)
    own_world = None
    try:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                return  # the parent is gone (even by kill -9): so is this process
            if msg[0] != "perform":
                return
            _, concept, scene, binding, over_pipe = msg
            try:
                if over_pipe:
                    world: Any = _WorldOverPipe(conn)
                else:
                    if own_world is None:
                        from sim.world import World

                        own_world = World().__enter__()
                    world = own_world
                conn.send(("done", perform_mod.perform(concept, scene, binding, world, rng)))
            except (EOFError, OSError):
                return
            except Exception as err:
                conn.send(("failed", _sendable(err)))
    finally:
        if own_world is not None:
            own_world.__exit__(None, None, None)


class ProcessPerformer:
    """A Performer (agent.session) that plans and checks in a child process.

    `world_for(scene, on_progress)` gives the world to execute in here (a RemoteWorld reset to
    the scene, say), or None to let the child use a pybullet world of its own. Performances take turns."""

    reports_progress = True
    """__call__ takes on_progress (passed to world_for)."""

    def __init__(self, seed: int, world_for: Callable[[Any, Any], Any] | None = None,
                 timeout_s: float = PERFORM_TIMEOUT_S) -> None:
        self.seed = seed
        self.world_for = world_for
        self.timeout_s = timeout_s
        self.last: Any = None
        """The latest PerformResult (what the agent just did: plan, execution, check)."""
        self.n_started = 0
        """Child processes started so far (1 unless one died)."""
        self._lock = threading.Lock()
        self._proc: Any = None
        self._conn: Any = None
        self._stop = StopDeadline(STOP_TIMEOUT_S)

    @property
    def pid(self) -> int | None:
        """The child's process id (None before the first performance or `start`)."""
        return None if self._proc is None else self._proc.pid

    @property
    def alive(self) -> bool:
        """Whether the child runs now."""
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> "ProcessPerformer":
        """Start the child now (else at the first performance)."""
        with self._lock:
            self._stop.clear()
            self._ensure()
        return self

    def _ensure(self) -> bool:
        """Whether a child serves (started now if need be); False once the service is stopping."""
        if self._proc is not None and self._proc.poll() is None:
            return True
        if self._stop.stopping:
            return False
        self._drop()
        mine, theirs = socket.socketpair()
        self._proc = subprocess.Popen([sys.executable, "-m", "agent.perform_worker", str(theirs.fileno()),
                                       str(self.seed + self.n_started)], pass_fds=(theirs.fileno(),), env=child_env(),
                                      stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,  # stdout: the service's
                                      **own_group())
        theirs.close()
        self._conn = Connection(mine.detach())
        self.n_started += 1
        return True

    def _drop(self) -> None:
        if self._conn is not None:
            self._conn.close()
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.kill()
            self._proc.wait(10)
        self._proc = self._conn = None

    def __call__(self, concept: Any, scene: Any, binding: Any, on_progress: Any = None) -> Any:
        world = self.world_for(scene, on_progress) if self.world_for is not None else None
        with self._lock:
            if not self._ensure():
                return self._stopped()
            conn = self._conn
            try:
                conn.send(("perform", concept, scene, dict(binding), world is not None))
                while True:
                    if not conn.poll(self.timeout_s):
                        raise TimeoutError(f"no performance within {self.timeout_s:g} s")
                    msg = conn.recv()
                    if msg[0] == "call":
                        try:
                            reply: tuple[str, Any] = ("ok", getattr(world, msg[1])(*msg[2]))
                        except Exception as err:
                            reply = ("err", _sendable(err))
                        conn.send(reply)
                    elif msg[0] == "done":
                        self.last = msg[1]
                        return self.last
                    else:
                        raise msg[1]
            except (EOFError, OSError, TimeoutError) as err:
                self._drop()
                if self._stop.stopping:  # the service is stopping (begin_close): said, not a failure to log
                    return self._stopped()
                _LOGGER.error("the performing process failed (%s): another starts at the next performance", err)
                raise RuntimeError("the performing process stopped") from err

    def _stopped(self) -> Any:
        from agent.perform import PerformResult
        from nlg.replies import stopped_for_shutdown

        self.last = PerformResult(False, stopped_for_shutdown(), None, None, None, 0.0)
        return self.last

    def begin_close(self, deadline: float | None = None) -> None:
        """Ask the child to stop and return at once (`close` then waits for it until `deadline`, a
        time.monotonic(); default STOP_TIMEOUT_S from now): the service signals all its children
        first and then waits for them together. A child in the middle of a performance is
        terminated (the performance fails; nothing it holds outlives it); no child starts again."""
        if not self._stop.begin(deadline):
            return
        if self._lock.acquire(blocking=False):
            try:
                if self._conn is not None:
                    try:
                        self._conn.send(("stop",))
                    except OSError:
                        pass
            finally:
                self._lock.release()
        else:
            proc = self._proc
            if proc is not None and proc.poll() is None:
                proc.terminate()

    def close(self) -> None:
        """Stop the child (begin_close, if not yet) and wait until it has left (killed past the deadline)."""
        self.begin_close()
        with self._lock:
            if self._proc is not None:
                self._stop.wait_or_kill(self._proc, "the performing process")
            self._drop()


def main(argv: list[str] | None = None) -> int:
    """`python -m agent.perform_worker FD SEED`: the child's side, on the socket FD."""
    args = sys.argv[1:] if argv is None else argv
    # Ctrl-C in a terminal reaches the whole process group: the agent decides when this child
    # ends (it closes the socket), so the child neither dies on it nor prints a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s perform-worker %(name)s: %(message)s")
    _serve(Connection(int(args[0])), int(args[1]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
