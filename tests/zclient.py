"""A zenoh client in its own process, for the secure-profile tests (tests/test_secure.py):

    python tests/zclient.py PROFILE open USER|none|wrong|tcp   -> {"opened": bool, "error": str}
    python tests/zclient.py PROFILE witness                    -> (until stdin closes) [[key, source], ...]
                                                                  (publications, and queries on dialogue/teach/*)
    python tests/zclient.py PROFILE stranger USER VICTIM_SID   -> what USER could see and do (JSON)

Prints one JSON document on stdout. Not a test module (no test_ prefix)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.bus.keys import ANY, Keys  # noqa: E402
from agent.bus.messages import (  # noqa: E402
    ConceptList,
    DialogueEnd,
    DialogueInput,
    DialogueStartRequest,
    DialogueTurn,
    ReplicaConcept,
    SimReset,
    decode,
)
from agent.bus.node import Inbox, RemoteError, publish, publish_error, request  # noqa: E402
from agent.bus.secure import config  # noqa: E402

K = Keys()
P = K.prefix


def _open(profile: str, who: str) -> dict:
    conf = config(profile, "client-alice")
    if who == "none":
        conf.insert_json5("transport/auth/usrpwd", json.dumps({"user": None, "password": None}))
    elif who == "wrong":
        conf.insert_json5("transport/auth/usrpwd", json.dumps({"user": "alice", "password": "not-her-password"}))
    elif who == "tcp":
        endpoint = json.loads(Path(profile, "profile.json").read_text())["endpoint"].replace("tls/", "tcp/")
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("transport/link/protocols", '["tcp"]')
    else:
        conf = config(profile, f"client-{who}")
    try:
        with zenoh.open(conf) as s:
            return {"opened": bool(list(s.info.routers_zid())), "error": ""}
    except zenoh.ZError as err:
        return {"opened": False, "error": str(err)}


def _witness(profile: str) -> list:
    seen = []
    with zenoh.open(config(profile, "agent")) as s:
        def on(sample: zenoh.Sample) -> None:
            try:
                src = decode(sample.payload.to_bytes(), max_bytes=None).source
            except Exception:
                src = None
            seen.append([str(sample.key_expr), src])
        def asked(query: zenoh.Query) -> None:  # a query that reached this witness (it never replies)
            try:
                src = decode(query.payload.to_bytes(), max_bytes=None).source if query.payload is not None else None
            except Exception:
                src = None
            seen.append([f"query {query.key_expr}", src])

        sub = s.declare_subscriber(f"{P}/**", on)
        teach = s.declare_queryable(K.dialogue_teach_as(ANY), asked, complete=False)
        print("ready", flush=True)
        sys.stdin.read()
        teach.undeclare()
        sub.undeclare()
    return seen


def _count(fn) -> object:
    try:
        return len(fn())
    except RemoteError as err:
        return f"error {err.code}"
    except TimeoutError as err:
        return f"timeout {err}"


def _stranger(profile: str, user: str, victim: str) -> dict:
    out: dict = {}
    heard: set[str] = set()
    victims = []
    with zenoh.open(config(profile, f"client-{user}")) as s, \
            Inbox(s, f"{P}/dialogue/turn/{user}-$*") as mine:
        # what reaches this process from others (its own puts are delivered locally too: not counted)
        remote = zenoh.Locality.REMOTE
        subs = [s.declare_subscriber(f"{P}/**", lambda x: heard.add(str(x.key_expr)), allowed_origin=remote),
                s.declare_subscriber(K.dialogue_turn(victim), victims.append, allowed_origin=remote)]
        time.sleep(1.0)
        # its own session works
        (env,) = request(s, K.dialogue_start_as(user), DialogueStartRequest(), timeout_s=10)
        sid = env.data.session_id
        publish(s, K.dialogue_input(sid), DialogueInput(text="forget around"), session_id=sid)
        turn = mine.get(20)
        out["own_session"] = sid
        out["forget_reply"] = turn.message(DialogueTurn).data.text if turn else None
        # a teaching session, its own or another's: zenoh drops the query (only teachers may ask)
        out["teach_own"] = _count(lambda: request(s, K.dialogue_teach_as(user), DialogueStartRequest(), timeout_s=3,
                                                  match_timeout_s=2))
        out["teach_victim"] = _count(lambda: request(s, K.dialogue_teach_as(victim.split("-")[0]),
                                                     DialogueStartRequest(), timeout_s=3, match_timeout_s=2))
        # another's (teaching) session: write, make it forget, take over, end
        publish(s, K.dialogue_input(victim), DialogueInput(text="cancel"), session_id=victim)
        publish(s, K.dialogue_input(victim), DialogueInput(text="forget around"), session_id=victim)
        publish(s, K.demo(victim), DialogueInput(text="not a demo"))
        publish(s, K.demo(sid), DialogueInput(text="a demonstration of mine"))
        out["start_victim"] = _count(lambda: request(s, K.dialogue_start_as(user), DialogueStartRequest(session_id=victim),
                                                     timeout_s=3, match_timeout_s=2))
        out["start_as_victim"] = _count(lambda: request(s, K.dialogue_start_as(victim.split("-")[0]),
                                                        DialogueStartRequest(session_id=victim), timeout_s=3,
                                                        match_timeout_s=2))
        out["end_victim"] = _count(lambda: request(s, K.dialogue_end(), DialogueEnd(session_id=victim), timeout_s=3,
                                                   match_timeout_s=2))
        # the table and the concepts
        scene = {"schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": 0.05,
                 "objects": [{"id": "red", "colour": "red", "position": [0.4, 0.3]}]}
        out["sim_reset"] = _count(lambda: request(s, K.sim_reset(), SimReset(scene=scene), timeout_s=3,
                                                  match_timeout_s=2))
        publish(s, K.replica_concept("around"), ReplicaConcept(name="around", updated_ms=int(time.time() * 1e3) + 10**9))
        publish_error(s, K, "agent", victim, "fake", "an error the agent did not send")
        (env,) = request(s, K.concepts(), timeout_s=10)
        assert isinstance(env.data, ConceptList)
        out["concepts"] = [c.name for c in env.data.concepts]
        time.sleep(1.5)
        out["heard"] = sorted(heard)
        out["victim_turns"] = len(victims)
        for sub in subs:
            sub.undeclare()
    return out


def main() -> None:
    profile, action, *rest = sys.argv[1:]
    if action == "open":
        doc = _open(profile, rest[0])
    elif action == "witness":
        doc = _witness(profile)
    elif action == "stranger":
        doc = _stranger(profile, rest[0], rest[1])
    else:
        raise SystemExit(f"unknown action {action!r}")
    print(json.dumps(doc), flush=True)


if __name__ == "__main__":
    main()
