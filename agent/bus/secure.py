"""The secure profile (docs/api.md, "The secure profile"): TLS, user/password authentication and a
zenoh access-control list, generated as zenoh config files.

`make_profile(dir, users)` writes into `dir`:

| file | what |
|---|---|
| `ca.pem` | the certificate authority clients trust (its key is not kept) |
| `router.pem`, `router-key.pem` | the TLS certificate of the listening end (localhost, 127.0.0.1 and any `hosts`) |
| `passwords.txt` | zenoh's user/password dictionary, `user:password` a line (mode 0600) |
| `router.json5` | the listening end: `showme run --secure DIR` (the agent is the router) or `showme router --config` |
| `agent.json5` | an agent joining a separate router (`showme run --secure DIR --connect ...`) |
| `sim.json5` | a simulator peer in its own process (`showme sim --mode client --config DIR/sim.json5`) |
| `client-<user>.json5` | each user's client config (its password inside: give it to that user only) |
| `profile.json` | users and roles, read by the agent (who may teach) |

Zenoh enforces all of it on the listening end: a client without a known user and password is
refused when it connects; the ACL (default deny) lets each user publish and subscribe only under
its own sessions (`<root>/v1/dialogue/*/<user>-$*`, `demo/<user>-$*`, `audio/<user>-$*`,
`error/chat/<user>-$*`...), start and end sessions only through `dialogue/start/<user>` and
`dialogue/end/<user>` (which makes the agent give it ids `<user>-...`), read concepts, info and
the table; only teachers may send whole demonstrations; `sim/reset`, `sim/execute`, the replica
keys and `error/agent/**` belong to the agents (and the sim role), and nothing else is allowed.
Concepts change only in teaching sessions, opened on `dialogue/teach/<user>`, which the ACL lets
only teachers query (each its own): the right to teach or forget is given by zenoh. What the ACL
cannot see, the content of a message, the agent decides by that: "forget around" in a session opened
on `dialogue/start/<user>` is refused in plain words.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import secrets
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import zenoh

from agent.bus.keys import VERSION, check_owner, check_root

ROLES = ("user", "teacher")
"""Roles a user can have: users talk to the agent and have it perform what it knows; teachers also
teach it new actions (demonstrations) and make it forget."""

SERVICE_USERS = ("agent", "sim")
"""Users of the service's own processes: every agent logs in as `agent`, a separate simulator as `sim`."""

DEFAULT_ENDPOINT = "tls/127.0.0.1:7447"
"""Where the secure profile listens unless told otherwise (loopback)."""

PROFILE = "profile.json"


class ProfileError(ValueError):
    """A secure profile that cannot be made or read, with the reason."""


# --- certificates ---------------------------------------------------------------------------

def _certificates(d: Path, hosts: Sequence[str], days: int) -> None:
    """ca.pem, router.pem, router-key.pem (ECDSA P-256), made with the `cryptography` library."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)
    start, end = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "showme secure profile CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(start).not_valid_after(end)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                       content_commitment=False, key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    key = ec.generate_private_key(ec.SECP256R1())
    names: list[x509.GeneralName] = []
    for host in dict.fromkeys(["localhost", "127.0.0.1", *hosts]):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")]))
            .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(start).not_valid_after(end)
            .add_extension(x509.SubjectAlternativeName(names), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
            .sign(ca_key, hashes.SHA256()))
    (d / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    (d / "router.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _private(d / "router-key.pem", key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                                      serialization.NoEncryption()))


def _private(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


# --- the access-control list -----------------------------------------------------------------

def _rule(rid: str, flow: str, messages: Sequence[str], keys: Sequence[str]) -> dict[str, Any]:
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": list(messages), "key_exprs": list(keys)}


def acl(root: str, users: Mapping[str, str]) -> dict[str, Any]:
    """zenoh's `access_control` section for `users` (name -> role), default deny."""
    p = f"{check_root(root)}/{VERSION}"
    rules = [_rule("service-in", "ingress", _ALL, [f"{p}/**"]), _rule("service-out", "egress", _ALL, [f"{p}/**"])]
    subjects = [{"id": "agent", "usernames": ["agent"]}]
    policies = [{"id": "agent", "rules": ["service-in", "service-out"], "subjects": ["agent"]}]
    sim_queries = [f"{p}/sim/reset", f"{p}/sim/state", f"{p}/sim/execute", f"{p}/sim/drag", f"{p}/sim/*/info"]
    rules += [
        _rule("sim-put", "ingress", ["put"], [f"{p}/scene/poses", f"{p}/error/sim/**"]),
        _rule("sim-serve", "ingress", ["declare_queryable", "reply"], sim_queries),
        _rule("sim-alive", "ingress", ["liveliness_token"], [f"{p}/alive/sim/*"]),
        _rule("sim-hear", "egress", ["query"], sim_queries),
        _rule("sim-see", "egress", ["declare_subscriber"], [f"{p}/scene/poses"]),
    ]
    subjects.append({"id": "sim", "usernames": ["sim"]})
    policies.append({"id": "sim", "rules": ["sim-put", "sim-serve", "sim-alive", "sim-hear", "sim-see"],
                     "subjects": ["sim"]})
    for user, role in sorted(users.items()):
        mine = f"{user}-$*"
        sends = [f"{p}/dialogue/input/{mine}", f"{p}/audio/{mine}", f"{p}/error/chat/{mine}"]
        if role == "teacher":
            sends.append(f"{p}/demo/{mine}")
        # dialogue/input: what the speech recogniser heard for the user's own sessions (the page shows it);
        # demo: the user's own demonstrations, so that a second client of the session tells them apart
        hears = [f"{p}/{k}/{mine}" for k in ("dialogue/turn", "dialogue/state", "dialogue/progress", "error/agent",
                                               "asr/partial", "asr/transcript", "tts/audio", "dialogue/input",
                                               "dialogue/performance", "dialogue/understood", "dialogue/setup", "error/asr",
                                               "demo")] + \
            [f"{p}/scene/poses"]
        asks = [f"{p}/dialogue/start/{user}", f"{p}/dialogue/end/{user}", f"{p}/concepts", f"{p}/concepts/*",
                f"{p}/*/*/info", f"{p}/sim/state", f"{p}/asr/transcribe"]
        if role == "teacher":
            # a teaching session (the only kind in which the agent learns or forgets), and moving the
            # blocks by hand: demonstrating on the page
            asks += [f"{p}/dialogue/teach/{user}", f"{p}/sim/drag"]
        ids = {k: f"{user}-{k}" for k in ("put", "sub", "ask", "alive", "see", "heard", "answers", "tokens")}
        rules += [
            _rule(ids["put"], "ingress", ["put"], sends),
            # and one subscriber for all of a session (agent.client's, in the agent's order): what reaches
            # it is still only what the egress rule below lets out
            _rule(ids["sub"], "ingress", ["declare_subscriber"], [*hears, f"{p}/*/*/{mine}"]),
            _rule(ids["ask"], "ingress", ["query"], asks),
            _rule(ids["alive"], "ingress", ["liveliness_token"], [f"{p}/alive/chat/{mine}"]),
            _rule(ids["see"], "ingress", ["liveliness_query", "declare_liveliness_subscriber"], [f"{p}/alive/**"]),
            _rule(ids["heard"], "egress", ["put"], hears),
            _rule(ids["answers"], "egress", ["reply"], asks),
            # what exists (declarations and tokens, e.g. the agent's queryable on dialogue/start/*), not what is said
            _rule(ids["tokens"], "egress", ["declare_subscriber", "declare_queryable", "liveliness_token"], [f"{p}/**"]),
        ]
        subjects.append({"id": f"user-{user}", "usernames": [user]})
        policies.append({"id": f"user-{user}", "rules": list(ids.values()), "subjects": [f"user-{user}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


_ALL = ("put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
        "liveliness_query", "declare_liveliness_subscriber")


# --- the profile -----------------------------------------------------------------------------

def _endpoint_host(endpoint: str) -> str:
    if not endpoint.startswith("tls/"):
        raise ProfileError(f"the secure profile listens on TLS: the endpoint must look like tls/127.0.0.1:7447, "
                           f"got {endpoint!r}")
    host = endpoint[len("tls/"):].rsplit(":", 1)[0]
    return host.strip("[]")


def make_profile(directory: str | os.PathLike[str], users: Mapping[str, str], *, root: str = "showme",
                 endpoint: str = DEFAULT_ENDPOINT, hosts: Sequence[str] = (), days: int = 365) -> dict[str, Any]:
    """Write a secure profile for `users` (name -> role in ROLES) into `directory` (created; certificates
    and passwords already there are kept, new users get new passwords); the profile document."""
    d = Path(directory).resolve()
    for user, role in users.items():
        check_owner(user, "a user name")
        if user in SERVICE_USERS or user == "router":
            raise ProfileError(f"user name {user!r} is taken by the service itself")
        if role not in ROLES:
            raise ProfileError(f"role of {user!r} must be one of {', '.join(ROLES)}, got {role!r}")
    host = _endpoint_host(endpoint)
    d.mkdir(parents=True, exist_ok=True)
    if not (d / "ca.pem").exists() or not (d / "router-key.pem").exists():
        _certificates(d, [host, *hosts], days)
    passwords = read_passwords(d)
    old = read_profile(d) if (d / PROFILE).exists() else {"users": {}}
    roles = {**old.get("users", {}), **users}
    for user in ("router", *SERVICE_USERS, *roles):
        passwords.setdefault(user, secrets.token_urlsafe(18))
    _private(d / "passwords.txt", "".join(f"{u}:{pw}\n" for u, pw in passwords.items()).encode())
    tls = {"root_ca_certificate": str(d / "ca.pem")}
    base = {"scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": {"link": {"protocols": ["tls"], "tls": tls}}}
    router = _merge(base, {
        "mode": "router", "listen": {"endpoints": [endpoint]},
        "transport": {"link": {"tls": {"listen_private_key": str(d / "router-key.pem"),
                                       "listen_certificate": str(d / "router.pem")}},
                      "auth": {"usrpwd": {"user": "router", "password": passwords["router"],
                                          "dictionary_file": str(d / "passwords.txt")}}},
        "access_control": acl(root, roles)})
    _write_json(d / "router.json5", router, private=True)

    def client(user: str) -> dict[str, Any]:
        return _merge(base, {"mode": "client", "connect": {"endpoints": [endpoint]}, "listen": {"endpoints": []},
                             "transport": {"auth": {"usrpwd": {"user": user, "password": passwords[user]}}}})

    for user in (*SERVICE_USERS, *roles):
        name = f"{user}.json5" if user in SERVICE_USERS else f"client-{user}.json5"
        _write_json(d / name, client(user), private=True)
    profile = {"schema": 1, "root": root, "endpoint": endpoint, "users": dict(sorted(roles.items()))}
    _write_json(d / PROFILE, profile)
    return profile


def read_passwords(directory: str | os.PathLike[str]) -> dict[str, str]:
    path = Path(directory) / "passwords.txt"
    if not path.exists():
        return {}
    out = {}
    for line in path.read_text().splitlines():
        if ":" in line:
            user, pw = line.split(":", 1)
            out[user] = pw
    return out


def read_profile(directory: str | os.PathLike[str]) -> dict[str, Any]:
    """profile.json of a profile directory (ProfileError when there is none)."""
    path = Path(directory) / PROFILE
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ProfileError(f"{directory} is not a secure profile ({err}); make one with "
                           f"`showme secure {directory} --user NAME`") from None
    if not isinstance(doc, dict) or doc.get("schema") != 1 or not isinstance(doc.get("users"), dict):
        raise ProfileError(f"{path} is not a secure profile document")
    return doc


def may_teach(profile: Mapping[str, Any]):
    """The agent's rule for a new session, by its owner and whether it was opened on
    dialogue/teach/<owner>: only teaching sessions may teach or forget, and zenoh's ACL lets only
    teachers open them (the role is checked here again). Sessions without an owner belong to the
    service's own processes (only they can reach plain dialogue/start) and may too."""
    users = dict(profile.get("users", {}))
    return lambda owner, teaching: owner is None or (teaching and users.get(owner) == "teacher")


def config(directory: str | os.PathLike[str], name: str, *, connect: Sequence[str] = ()) -> zenoh.Config:
    """The zenoh.Config of one of the profile's files ('router', 'agent', 'sim', 'client-alice'); scouting
    stays off; `connect` replaces the endpoints a client config connects to."""
    path = Path(directory) / f"{name}.json5"
    if not path.exists():
        read_profile(directory)  # no profile there at all: say how to make one
        raise ProfileError(f"{path} does not exist (users: see {Path(directory) / PROFILE})")
    conf = zenoh.Config.from_file(str(path))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


def _merge(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def _write_json(path: Path, doc: Mapping[str, Any], private: bool = False) -> None:
    data = (json.dumps(doc, indent=2) + "\n").encode()
    if private:
        _private(path, data)
    else:
        path.write_bytes(data)
