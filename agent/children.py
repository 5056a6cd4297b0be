"""What the service's child processes share (agent.perform_worker's performer, agent.sim_process's
simulator): how they are started (their environment, a process group of their own) and how they
are stopped (told first, all at once, then waited for until one deadline, killed past it)."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

_LOGGER = logging.getLogger(__name__)


def own_group() -> dict[str, Any]:
    """subprocess.Popen's keywords that put a child of the service in a process group of its own
    (Python >= 3.11; before, nothing): Ctrl-C in a terminal signals the foreground group, and the
    agent, not the keyboard, decides when its children end (it tells them all at once). The child
    also ignores SIGINT from its first line of Python on, but a Ctrl-C in the seconds it imports
    numpy and pybullet would otherwise end it with a KeyboardInterrupt traceback."""
    return {"process_group": 0} if sys.version_info >= (3, 11) else {}


def child_env(**extra: str) -> dict[str, str]:
    """The environment for a child `python -m agent....` of this service: this checkout's packages
    first on PYTHONPATH (wherever the checkout is), and `extra`."""
    root = str(Path(__file__).resolve().parents[1])
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p),
            **extra}


class StopDeadline:
    """When a child was asked to stop (its owner's begin_close) and by when it must have left.

    The service tells all its children first (agent.app.stop_children, one deadline for all) and
    then waits for each: `begin` marks the child as stopping, `wait_or_kill` waits for it."""

    def __init__(self, default_s: float) -> None:
        self.default_s = default_s
        """The deadline, from the moment of `begin`, when it is given none."""
        self.by: float | None = None
        """The time.monotonic() by which the child must have left; None while it serves."""

    @property
    def stopping(self) -> bool:
        return self.by is not None

    def begin(self, deadline: float | None = None) -> bool:
        """Mark the child as stopping, by `deadline` (default: default_s from now); False (and
        the first deadline kept) when it already was."""
        if self.by is not None:
            return False
        self.by = time.monotonic() + self.default_s if deadline is None else deadline
        return True

    def clear(self) -> None:
        """Serving again (a child started after a close)."""
        self.by = None

    def left_s(self) -> float:
        """Seconds until the deadline (0 past it); default_s when not stopping."""
        return self.default_s if self.by is None else max(self.by - time.monotonic(), 0.0)

    def wait_or_kill(self, proc: subprocess.Popen[Any], what: str) -> None:
        """Wait for `proc` until the deadline; past it, say so and kill it."""
        try:
            proc.wait(self.left_s())
        except subprocess.TimeoutExpired:
            _LOGGER.warning("%s did not stop in time: killing it", what)
            proc.kill()
            proc.wait(10)
