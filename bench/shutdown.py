"""How long `showme run` takes to stop on Ctrl-C (issue 11: its children ended one after the other).

Starts `showme run` (agent, simulator child, performing child, a fresh store) in a process group
of its own, waits until it serves and both children run, then sends SIGINT to the whole group (as
Ctrl-C in a terminal does) and times how long until every process of the group is gone. Repeats
--rounds times and prints each time, their median and max, and the machine's load average (a
shared machine is noisy: compare figures of one run, e.g. with --agent-arg to vary the service).
Also checks that the stop was quiet (status 0, no traceback on stderr).

    .venv/bin/python bench/shutdown.py [--rounds 5] [--busy N] [--performing]

--busy N runs N busy loops (one process each) during the rounds, to measure under load;
--performing sends the Ctrl-C while the agent performs (a client taught it 'around' and asked
for it again), when every child has work in hand.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.app import start_interruptible  # noqa: E402
from agent.bus.config import free_port  # noqa: E402

CHILDREN = ("agent.sim_process", "agent.perform_worker")


def _group(pgid: int) -> list[str]:
    out = subprocess.run(["ps", "-o", "args=", "-g", str(pgid)], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if line.strip()]


def _performing(endpoint: str) -> Any:
    """A client that teaches 'around' (synthetic demonstration, every question answered yes) and
    then asks for it again: returned, with its zenoh session, once the agent announced it."""
    from agent.bus.messages import Act, Expects
    from agent.client import Client, client_config
    from agent.core import synthetic
    from sim.capture import demo_message

    client = Client(zenoh.open(client_config(endpoint, mode="peer")), timeout_s=240)
    chat = client.conversation()
    reply = chat.say("Can you move the red block around the green block?")
    reply = chat.show(demo_message(synthetic.around(clockwise=True, wobble=0.25)))
    while reply.expects == Expects.YES_NO:
        reply = chat.say("yes")
    chat.send("do it again")
    for event in chat.events(240):
        if event.kind == "turn" and event.data.act == Act.PERFORM_START:
            return client
    raise RuntimeError("no performance started")


def one_stop(store: Path, agent_args: list[str], performing: bool = False) -> tuple[float, int, str]:
    """Seconds from SIGINT to the whole group gone, the exit status, and stderr's tail; with
    `performing`, the SIGINT comes while the agent performs."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cmd = [str(Path(sys.executable).with_name("showme")), "run", "--listen", endpoint,
           "--store", str(store), *agent_args]
    # Ctrl-C's own disposition, even when this bench runs in the background
    proc = start_interruptible(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        if "ready" not in json.loads(line or "{}"):
            raise RuntimeError(f"showme run did not start: {line!r}")
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not all(any(c in p for p in _group(proc.pid)) for c in CHILDREN):
            time.sleep(0.2)
        client = _performing(endpoint) if performing else None
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=300)
        while _group(proc.pid) and time.monotonic() - t0 < 300:  # children outliving the agent count too
            time.sleep(0.05)
        took = time.monotonic() - t0
        if client is not None:
            client.session.close()
        return took, proc.returncode, err[-2000:]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--busy", type=int, default=0, help="busy loops running meanwhile (load)")
    ap.add_argument("--agent-arg", action="append", default=[], help="an extra argument of `showme run`")
    ap.add_argument("--performing", action="store_true", help="Ctrl-C while the agent performs (a taught 'around')")
    args = ap.parse_args()
    loops = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.busy)]
    times = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(args.rounds):
                took, status, err = one_stop(Path(tmp) / f"c{i}.db", args.agent_arg, args.performing)
                quiet = status == 0 and "Traceback" not in err and "KeyboardInterrupt" not in err
                times.append(took)
                print(f"round {i + 1}: stopped in {took:.2f} s, status {status}, {'quiet' if quiet else 'NOT QUIET'}"
                      f"  (load {os.getloadavg()[0]:.2f})", flush=True)
                if not quiet:
                    print(err, file=sys.stderr)
    finally:
        for p in loops:
            p.kill()
            p.wait()
    print(f"shutdown after SIGINT{' mid-performance' if args.performing else ''}: median {statistics.median(times):.2f} s, max {max(times):.2f} s over "
          f"{len(times)} rounds, {args.busy} busy loops, load {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
