"""Where the page listens: loopback unless the secure profile's authentication is on (standard
library only, so that the commands' options load without the web framework)."""

from __future__ import annotations

DEFAULT_HOST = "127.0.0.1"
"""Where the page is served unless told otherwise: this machine only."""
DEFAULT_PORT = 7480
"""The page's default port (zenoh's 7447 and this one are easy to tell apart)."""

LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})
"""Hosts that keep the page on this machine."""


class NotLoopback(ValueError):
    """The page was asked to listen beyond this machine without authentication."""


def check_host(host: str, *, authenticated: bool) -> str:
    """`host` if the page may listen there: loopback always, another address only with the secure
    profile's authentication (NotLoopback otherwise, saying what is missing)."""
    if host in LOOPBACK_HOSTS or host.startswith("127."):
        return host
    if not authenticated:
        raise NotLoopback(
            f"the page would listen on {host}, beyond this machine, where anyone who reaches it could talk to the "
            "agent and move the blocks; it listens only on loopback (127.0.0.1) unless the secure profile's "
            "authentication is on (--secure)")
    return host


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "LOOPBACK_HOSTS", "NotLoopback", "check_host"]
