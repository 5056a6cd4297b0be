"""Test helper (not shipped): a child process that listens on a port free_port() drew, drawn again
when another process took that port before the child could bind it.

agent.bus.config.free_port() draws below the kernel's ephemeral range, so no outgoing connection
and no bind to port 0 can take it meanwhile; only another free_port() of a test running at the same
time could (rarely). The child then ends before its ready line, saying so on stderr.
"""

from __future__ import annotations

import selectors
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

PORT_TAKEN = ("Address already in use", "the port is taken")
"""What a child says on stderr when it cannot listen (zenoh's error; `showme run`/`web`'s message)."""

T = TypeVar("T")


class NotReady(RuntimeError):
    """The child ended before its ready line; `port_taken` when because its port was taken."""

    def __init__(self, message: str, port_taken: bool) -> None:
        super().__init__(message)
        self.port_taken = port_taken


def ready_line(proc: subprocess.Popen, log: Path, timeout_s: float = 120.0) -> str:
    """The child's first stdout line (its ready line); NotReady when it ended first."""
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    if not sel.select(timeout_s):
        raise TimeoutError(f"`{' '.join(map(str, proc.args[1:3]))}` printed no ready line in {timeout_s:g} s; see {log}")
    line = proc.stdout.readline()
    if line:
        return line
    proc.wait(timeout=30)
    said = Path(log).read_text()
    raise NotReady(f"`{' '.join(map(str, proc.args[1:3]))}` ended ({proc.returncode}) before it was ready: "
                   f"{said[-2000:]}", port_taken=any(p in said for p in PORT_TAKEN))


def start_listening(start: Callable[[int], T], *, attempts: int = 3) -> tuple[T, int]:
    """`start(port)` with a port from free_port() (it starts the child and waits for its ready line
    with ready_line()); what it returned, and the port. When the child could not listen because the
    port was taken, start is called again with a new port, up to `attempts` times."""
    from agent.bus.config import free_port

    for attempt in range(attempts):
        port = free_port()
        try:
            return start(port), port
        except NotReady as err:
            if not err.port_taken or attempt + 1 == attempts:
                raise
    raise AssertionError("unreachable")
