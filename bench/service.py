"""How the dialogue service holds up under many clients at once (issue 11).

Starts `showme run` (agent, simulator peer, performer, a fresh store) in its own process and talks
to it over zenoh on loopback from this process, one thread per dialogue session:

1. text turns of 20 sessions (a request for an unknown action, "cancel", "what do you know?", over
   and over, a turn every second or so each, as people type), with nothing else going on;
2. the same while one more session performs a learned action again and again (planning and
   physics while the others chat); phases 1 and 2 alternate (--rounds), so that the load of a
   shared machine drifting during the run weighs on both alike;
3. throughput: turns per second with 20 and with 100 sessions talking back to back (each session
   sends its next turn as soon as the agent has answered the last).

Prints p50, p95 and max of the text turns (ms) for 1 and 2, their ratio, and the throughputs; the
machine's load average goes with the figures (timings on a shared machine are noisy: compare the
ratios of one run). `showme run` plans performances in a child process (agent.perform_worker)
and runs the simulator peer's physics in another (agent.sim_process); with --compare, phases 1
and 2 are run again, in the same invocation, against a `showme run --sim-in-process` (pybullet on
the agent's threads) and a `showme run --sim-in-process --perform-in-process` (the planner too).

`--compare-nice 0,5` runs phases 1 and 2 against the simulator child at each nice level instead
(agent.sim_process.NICE; the median performance's seconds with them).

    .venv/bin/python bench/service.py [--seconds 20] [--rounds 4] [--sessions 20] [--many 100] [--compare]
        [--compare-nice A,B] [--agent-arg ARG]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.bus.config import free_port, loopback_config  # noqa: E402
from agent.bus.keys import Keys  # noqa: E402
from agent.bus.messages import (  # noqa: E402
    DialogueInput,
    DialogueStartRequest,
    DialogueTurn,
    Expects,
)
from agent.bus.node import Inbox, alive_peers, publish, request, wait_until  # noqa: E402
from sim.capture import demo_message  # noqa: E402
from agent.core import synthetic  # noqa: E402

KEYS = Keys()
CHAT = ("Can you move the red block toward the blue block?", "cancel", "what do you know?")
"""One round of a chatting session: an unknown action (asks for a demonstration), cancel, a question."""


class Client:
    """One dialogue session that hears only its own turns (a bench client does not pay for the others')."""

    def __init__(self, session: zenoh.Session, timeout_s: float = 120.0) -> None:
        self.session = session
        self.timeout_s = timeout_s
        (env,) = request(session, KEYS.dialogue_start(), DialogueStartRequest(), timeout_s=30)
        self.sid = env.data.session_id
        self.turns = Inbox(session, KEYS.dialogue_turn(self.sid)).__enter__()
        time.sleep(0.05)

    def collect(self) -> list[DialogueTurn]:
        out = []
        while True:
            item = self.turns.get(self.timeout_s)
            if item is None:
                raise TimeoutError(f"no turn in session {self.sid} within {self.timeout_s} s")
            turn = item.message(DialogueTurn).data
            out.append(turn)
            if turn.expects != Expects.NONE:
                return out

    def say(self, text: str) -> list[DialogueTurn]:
        publish(self.session, KEYS.dialogue_input(self.sid), DialogueInput(text=text), session_id=self.sid)
        return self.collect()

    def show(self, demo) -> list[DialogueTurn]:
        publish(self.session, KEYS.demo(self.sid), demo_message(demo), session_id=self.sid)
        return self.collect()

    def close(self) -> None:
        self.turns.__exit__()


def chat_for(client: Client, stop: threading.Event, latencies: list[float], pause_s: float, seed: int) -> None:
    """Say CHAT over and over: back to back (pause_s 0), or like a person, a turn every pause_s on average."""
    rng = np.random.default_rng(seed)
    i = 0
    if pause_s:
        time.sleep(rng.uniform(0, pause_s))
    while not stop.is_set():
        t0 = time.perf_counter()
        client.say(CHAT[i % len(CHAT)])
        latencies.append(time.perf_counter() - t0)
        i += 1
        if pause_s:
            stop.wait(rng.uniform(0.5, 1.5) * pause_s)


def run_chat(clients: list[Client], seconds: float, pause_s: float = 0.0) -> tuple[list[float], float]:
    """Every client chats for `seconds`; (latencies of every turn, turns per second)."""
    stop = threading.Event()
    lats: list[list[float]] = [[] for _ in clients]
    threads = [threading.Thread(target=chat_for, args=(c, stop, lat, pause_s, i), daemon=True)
               for i, (c, lat) in enumerate(zip(clients, lats))]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join(180)
    wall = time.perf_counter() - t0
    flat = [x for lat in lats for x in lat]
    return flat, len(flat) / wall


def figures(lat: list[float]) -> dict[str, float]:
    ms = np.array(lat) * 1000
    return {"n": int(ms.size), "p50_ms": round(float(np.percentile(ms, 50)), 1),
            "p95_ms": round(float(np.percentile(ms, 95)), 1), "max_ms": round(float(ms.max()), 1)}


CONFIGS = {
    "children": [],
    "sim in process": ["--sim-in-process"],
    "all in process": ["--sim-in-process", "--perform-in-process"],
}
"""What --compare runs, in this order: `showme run` as it comes (physics in the simulator's child
process, planning in the performing child), the simulator peer on the agent's threads, and both."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="length of each measured phase")
    ap.add_argument("--rounds", type=int, default=4,
                    help="phases 1 and 2 alternate this many times (seconds/rounds each), so that the machine's "
                         "load drifting during the run weighs on both alike")
    ap.add_argument("--sessions", type=int, default=20, help="chatting sessions in phases 1 and 2")
    ap.add_argument("--many", type=int, default=100, help="sessions for the second throughput figure")
    ap.add_argument("--pause", type=float, default=1.0,
                    help="mean seconds between a chatting session's turns in phases 1 and 2 (a person's pace)")
    ap.add_argument("--agent-arg", action="append", default=[], metavar="ARG",
                    help="one more argument for `showme run` (repeatable), e.g. --agent-arg=--no-sim: the "
                         "performances then run in the performing child's own world, not on the sim peer")
    ap.add_argument("--compare", action="store_true",
                    help="also phases 1 and 2 against `showme run --sim-in-process` and with "
                         "`--perform-in-process` too, in the same run")
    ap.add_argument("--compare-nice", metavar="A,B", default=None,
                    help="phases 1 and 2 against `showme run --sim-nice A` then `--sim-nice B` (the simulator "
                         "child's priority), in the same run")
    args = ap.parse_args(argv)
    if args.compare_nice:
        return compare_nice(args, [int(n) for n in args.compare_nice.split(",")])
    results = {}
    for label, extra in list(CONFIGS.items())[:len(CONFIGS) if args.compare else 1]:
        print(f"--- showme run {' '.join(extra)} ({label})", flush=True)
        got = _with_agent([*extra, *args.agent_arg], lambda session, pid: _bench(session, args, pid, full=not results))
        if got is None:
            return 1
        results[label] = got
    if args.compare:
        print(f"{'text turns, ms':36} {'quiet p50':>9} {'p95':>7} {'performing p50':>15} {'p95':>7} {'max':>7} {'load':>5}")
        for label, r in results.items():
            q, b = r["quiet"], r["performing"]
            print(f"{label + ' (' + ' '.join(CONFIGS[label]) + ')':36} {q['p50_ms']:9.1f} {q['p95_ms']:7.1f} "
                  f"{b['p50_ms']:15.1f} {b['p95_ms']:7.1f} {b['max_ms']:7.1f} {r['load'][0]:5.1f}")
        a = results["children"]["performing"]["p95_ms"]
        for label in list(CONFIGS)[1:]:
            print(f"p95 while one performs, children / {label}: {a / results[label]['performing']['p95_ms']:.2f}")
        print(json.dumps({"compare": results}))
    return 0


def memory(pid: int) -> dict[str, float]:
    """Resident memory (MiB) of process `pid` and of each of its children (Linux /proc)."""
    out = {}
    for p in _processes(pid):
        try:
            with open(f"/proc/{p}/status") as f:
                out[_name(p, pid)] = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:")) / 1024
        except (OSError, StopIteration):
            pass
    return out


def _with_agent(extra: list[str], body) -> dict | None:
    """body(session, pid) against a `showme run` of its own (a fresh store), in its own process `pid`."""
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        log = open(Path(tmp) / "agent.log", "w")
        showme = str(Path(sys.executable).with_name("showme"))
        agent = subprocess.Popen([showme, "run", "--listen", f"tcp/127.0.0.1:{port}", "--store",
                                  str(Path(tmp) / "c.db"), "--instance", "bench", *extra], stdout=subprocess.PIPE,
                                 stderr=log, text=True)
        try:
            if not agent.stdout.readline():
                print(Path(tmp, "agent.log").read_text()[-3000:], file=sys.stderr)
                return None
            with zenoh.open(loopback_config(connect=[f"tcp/127.0.0.1:{port}"])) as session:
                wait_until(lambda: any(r == "agent" for r, _ in alive_peers(session, KEYS)), 30, "the agent")
                out = body(session, agent.pid)
                out["rss_mib"] = memory(agent.pid)
                print("memory (RSS, MiB): " + ", ".join(f"{k} {v:.0f}" for k, v in out["rss_mib"].items()), flush=True)
                return out
        finally:
            agent.terminate()
            agent.wait(timeout=60)
            log.close()


class Performing:
    """The teacher's session performing its action again and again (on a thread) while started."""

    def __init__(self, teacher: Client) -> None:
        self.teacher = teacher
        self.seconds: list[float] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _again(self) -> None:
        while not self._stop.is_set():
            t = time.perf_counter()
            turns = self.teacher.say("do it again")
            if turns[-1].act.value == "perform_done":
                self.seconds.append(time.perf_counter() - t)

    def __enter__(self) -> "Performing":
        self._stop.clear()
        self._thread = threading.Thread(target=self._again, daemon=True)
        self._thread.start()
        time.sleep(0.5)  # the first performance under way
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        assert self._thread is not None
        self._thread.join(180)  # the performance under way ends first


def _processes(pid: int) -> list[int]:
    """`pid` and its children."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [pid, *(int(k) for k in f.read().split())]
    except OSError:
        return [pid]


def _name(p: int, agent: int) -> str:
    """'showme run' for the agent, else the module a child runs (agent.sim_process, agent.perform_worker)."""
    if p == agent:
        return "showme run"
    with open(f"/proc/{p}/cmdline", "rb") as f:
        args = f.read().decode(errors="replace").split("\0")
    return args[args.index("-m") + 1] if "-m" in args else Path(args[0]).name


def cpu_seconds(pid: int) -> dict[str, float]:
    """Processor seconds (user + system) used so far by process `pid` and by each of its children."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for p in _processes(pid):
        try:
            with open(f"/proc/{p}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            out[_name(p, pid)] = (int(fields[11]) + int(fields[12])) / tick
        except OSError:
            continue
    return out


def _bench(session: zenoh.Session, args: argparse.Namespace, pid: int, full: bool = True) -> dict:
    teacher = Client(session)
    teacher.say("Can you move the red block around the green block?")
    teacher.show(synthetic.around(clockwise=True, wobble=0.25))
    while True:  # "yes" to whatever it asks; the last answer's reply is the first performance
        t0 = time.perf_counter()
        done = teacher.say("yes")
        if done[-1].expects != Expects.YES_NO:
            break
    perform_s = time.perf_counter() - t0
    print(f"taught 'around'; the first performance: {done[-1].text!r} in {perform_s:.1f} s", flush=True)

    clients = [Client(session) for _ in range(args.sessions)]
    quiet: list[float] = []
    busy: list[float] = []
    performing = Performing(teacher)
    loads = [os.getloadavg()[0]]
    used: dict[str, dict[str, float]] = {"quiet": {}, "performing": {}}
    walls = {"quiet": 0.0, "performing": 0.0}

    def phase(name: str, into: list[float]) -> None:
        before, t0 = cpu_seconds(pid), time.perf_counter()
        into += run_chat(clients, args.seconds / max(1, args.rounds), args.pause)[0]
        walls[name] += time.perf_counter() - t0
        for proc, s in cpu_seconds(pid).items():
            used[name][proc] = used[name].get(proc, 0.0) + s - before.get(proc, 0.0)

    for _ in range(max(1, args.rounds)):  # quiet, performing, quiet, performing...
        phase("quiet", quiet)
        with performing:
            phase("performing", busy)
        loads.append(os.getloadavg()[0])
    performances = performing.seconds
    cpu = {name: {proc: round(100 * s / walls[name], 1) for proc, s in got.items()} for name, got in used.items()}
    print("processor use (% of one core): " + "; ".join(
        f"{name}: " + ", ".join(f"{proc} {v:.0f}%" for proc, v in got.items()) for name, got in cpu.items()), flush=True)

    q, b = figures(quiet), figures(busy)
    load = [round(float(np.mean(loads)), 1), round(min(loads), 1), round(max(loads), 1)]
    load_line = f"load average (1 min) during phases 1 and 2: mean {load[0]:.1f}, {load[1]:.1f} to {load[2]:.1f} on {os.cpu_count()} cores"
    if not full:
        for c in clients + [teacher]:
            c.close()
        print(load_line)
        print(f"text turns, ms: quiet p50 {q['p50_ms']:.1f} p95 {q['p95_ms']:.1f}; while one performs p50 "
              f"{b['p50_ms']:.1f} p95 {b['p95_ms']:.1f} max {b['max_ms']:.1f} ({len(performances)} performances)")
        return {"quiet": q, "performing": b, "n_performances": len(performances), "load": load, "cpu_pct": cpu,
                "perform_median_s": round(float(np.median(performances)), 2) if performances else float("nan")}
    _lat, quiet_rate = run_chat(clients, args.seconds)
    many = clients + [Client(session) for _ in range(max(0, args.many - len(clients)))]
    _lat_many, many_rate = run_chat(many, args.seconds)
    for c in many + [teacher]:
        c.close()

    print(load_line)
    print(f"{'text turns, ms':34} {'n':>6} {'p50':>8} {'p95':>8} {'max':>8}")
    print(f"{f'{args.sessions} sessions, a turn every ~{args.pause:g} s':34} {q['n']:6d} {q['p50_ms']:8.1f} {q['p95_ms']:8.1f} {q['max_ms']:8.1f}")
    print(f"{'... while one session performs':34} {b['n']:6d} {b['p50_ms']:8.1f} {b['p95_ms']:8.1f} {b['max_ms']:8.1f}")
    print(f"performances meanwhile: {len(performances)} (median {np.median(performances) if performances else 0:.1f} s)")
    print(f"p95 ratio performing/quiet: {b['p95_ms'] / q['p95_ms']:.2f}")
    print(f"throughput, back to back: {quiet_rate:.0f} turns/s with {args.sessions} sessions, "
          f"{many_rate:.0f} turns/s with {len(many)}")
    out = {"quiet": q, "performing": b, "n_performances": len(performances),
           "throughput": {str(args.sessions): round(quiet_rate, 1), str(len(many)): round(many_rate, 1)},
           "load": load, "cpu_pct": cpu}
    print(json.dumps(out))
    return out


def compare_nice(args: argparse.Namespace, levels: list[int]) -> int:
    """Phases 1 and 2 against a `showme run --sim-nice N` of each level in turn (no throughput phase)."""
    results = {}
    for n in levels:
        print(f"--- showme run --sim-nice {n}", flush=True)
        got = _with_agent([f"--sim-nice={n}", *args.agent_arg], lambda session, pid: _bench(session, args, pid, full=False))
        if got is None:
            return 1
        results[n] = got
    print(f"{'sim nice':>8} {'quiet p50':>9} {'p95':>7} {'performing p50':>15} {'p95':>7} {'max':>7} "
          f"{'performances':>12} {'median s':>8} {'load':>5}")
    for n, r in results.items():
        q, b = r["quiet"], r["performing"]
        print(f"{n:8d} {q['p50_ms']:9.1f} {q['p95_ms']:7.1f} {b['p50_ms']:15.1f} {b['p95_ms']:7.1f} {b['max_ms']:7.1f} "
              f"{r['n_performances']:12d} {r['perform_median_s']:8.1f} {r['load'][0]:5.1f}")
    print(json.dumps({"compare_nice": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
