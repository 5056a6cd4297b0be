"""The page with the secure profile (agent/bus/secure.py, docs/api.md "The secure profile").

A person logs in to the page with the user name and password the profile gave them (HTTP Basic,
over HTTPS with the profile's certificate); the page then speaks to the bus as that user, on a
zenoh session of its own opened with that user's client config (`client-<user>.json5`: TLS and the
user's login), so the router's ACL applies to what the page does exactly as to any client of that
user: its dialogue sessions are `<user>-...` (started on `dialogue/start/<user>`, or for a teacher
teaching sessions on `dialogue/teach/<user>`), it hears only
those, and only a teacher may demonstrate and move the blocks. The profile's own users (router,
agent, sim) cannot log in to the page.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True, slots=True)
class SecurePage:
    """What WebServer needs to serve the page under a secure profile."""

    bus_factory: Callable[..., contextlib.AbstractContextManager[Any]]
    """`bus_factory(user=..., on_poses=..., on_presence=...)`: that user's WebBus on its own zenoh session."""
    authenticate: Callable[[Any], str | None]
    """HTTP Basic against the profile's users' passwords."""
    ssl_certfile: str
    ssl_keyfile: str
    """The profile's TLS certificate and key (for localhost, 127.0.0.1 and the hosts it was made for)."""
    ca: str
    """The certificate authority a browser must trust (ca.pem)."""
    users: Mapping[str, str]
    """User name -> role (user or teacher)."""

    def server(self, *, host: str, port: int) -> Any:
        """The WebServer serving the page with these logins and this certificate."""
        from agent.web.server import WebServer

        return WebServer(self.bus_factory, host=host, port=port, authenticate=self.authenticate,
                         ssl_certfile=self.ssl_certfile, ssl_keyfile=self.ssl_keyfile)


def secure_page(directory: str | os.PathLike[str], keys: Any, *, connect: Sequence[str] = ()) -> SecurePage:
    """The page's logins, buses and certificate from the profile in `directory`; `connect` replaces
    where the users' sessions connect (default: the profile's endpoint). ProfileError when the
    directory is no profile or lacks a user's files."""
    from agent.bus.secure import ProfileError, read_passwords, read_profile
    from agent.bus.secure import config as secure_config
    from agent.web.bus import WebBus
    from agent.web.server import basic_auth

    d = Path(directory)
    users = {str(u): str(r) for u, r in read_profile(d)["users"].items()}
    passwords = {u: pw for u, pw in read_passwords(d).items() if u in users}
    missing = [u for u in users if u not in passwords or not (d / f"client-{u}.json5").exists()]
    if missing:
        raise ProfileError(f"{d} has no password or client config for {', '.join(sorted(missing))} "
                           f"(make the profile again with `showme secure {d} ...`)")
    for name in ("router.pem", "router-key.pem", "ca.pem"):
        if not (d / name).exists():
            raise ProfileError(f"{d / name} does not exist: the page needs the profile's certificate for HTTPS")

    @contextlib.contextmanager
    def bus_factory(*, user: str = "", **callbacks: Any) -> Iterator[WebBus]:
        import zenoh

        if user not in users:  # authenticate admits only these
            raise PermissionError(f"{user!r} is not a user of the profile")
        with zenoh.open(secure_config(d, f"client-{user}", connect=connect)) as session, \
                WebBus(session, keys, owner=user, may_teach=users[user] == "teacher", **callbacks) as bus:
            yield bus

    return SecurePage(bus_factory=bus_factory, authenticate=basic_auth(passwords),
                      ssl_certfile=str(d / "router.pem"), ssl_keyfile=str(d / "router-key.pem"),
                      ca=str(d / "ca.pem"), users=users)


__all__ = ["SecurePage", "secure_page"]
