"""Ctrl-C on `showme talk` and `showme listen`: the Vosk child stops with its parent, no orphan, no traceback.

Real processes: the command as a person starts it (its own process group, Ctrl-C's default
disposition, agent.app.start_interruptible), its real Vosk child, and a SIGINT sent to the whole
group as a terminal's Ctrl-C is.
"""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from alsamic import DEVICE, device_pcm

SHOWME = str(Path(sys.executable).with_name("showme"))


def vosk_child(parent: int, timeout_s: float = 120.0) -> int:
    """The pid of `parent`'s Vosk child (nlu.asr --child), once it runs."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        out = subprocess.run(["ps", "-o", "pid=,args=", "--ppid", str(parent)], capture_output=True, text=True).stdout
        for line in out.splitlines():
            pid, _, args = line.strip().partition(" ")
            if "nlu.asr --child" in args:
                return int(pid)
        time.sleep(0.2)
    raise AssertionError(f"no Vosk child of {parent} within {timeout_s} s")


def gone(pid: int, timeout_s: float = 15.0) -> bool:
    """Whether `pid` has ended (or is only a zombie) within `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return True
        if state in ("Z", "X"):
            return True
        time.sleep(0.1)
    return False


def interrupt(proc: subprocess.Popen, first_line: str) -> tuple[int, str, str, int]:
    """Wait for the Vosk child and the stdout line starting `first_line`, then Ctrl-C the group:
    (return code, stdout, stderr, the child's pid)."""
    out = []
    try:
        child = vosk_child(proc.pid)
        # its own process group: a Ctrl-C in the terminal reaches the command, which stops the child
        assert os.getpgid(child) != os.getpgid(proc.pid)
        for line in proc.stdout:
            out.append(line)
            if line.startswith(first_line):
                break
        assert out and out[-1].startswith(first_line), "".join(out)
        os.killpg(proc.pid, signal.SIGINT)
        rest, err = proc.communicate(timeout=120)  # a bound against a hang, not a timing
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    return proc.returncode, "".join(out) + rest, err, child


def test_ctrl_c_stops_talk_and_its_vosk_child(utterance_wav, tmp_path):
    from agent.app import start_interruptible

    wav = str(utterance_wav("move the red block around the green block"))
    # many turns: the conversation is still going when Ctrl-C comes
    cmd = [SHOWME, "talk", "--no-speech", "--no-perform", "--store", str(tmp_path / "c.db"),
           "--out", str(tmp_path / "talk")] + [wav] * 40
    proc = start_interruptible(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rc, out, err, child = interrupt(proc, "agent: ")
    assert rc == 130, err[-3000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-3000:]
    assert out.count("you: ") < 40, out  # stopped in the middle, not at the end
    assert gone(child), f"the Vosk child {child} outlived `showme talk`"


def test_a_killed_talk_leaves_no_vosk_child(utterance_wav, tmp_path):
    """The parent killed outright (no cleanup at all): the child ends at the end of its stdin."""
    from agent.app import start_interruptible

    wav = str(utterance_wav("move the red block around the green block"))
    cmd = [SHOWME, "talk", "--no-speech", "--no-perform", "--store", str(tmp_path / "c.db"),
           "--out", str(tmp_path / "talk")] + [wav] * 40
    proc = start_interruptible(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        child = vosk_child(proc.pid)
        for line in proc.stdout:
            if line.startswith("agent: "):
                break
        proc.kill()
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert gone(child), f"the Vosk child {child} outlived its killed parent"


def test_ctrl_c_stops_listen_and_its_vosk_child(alsa_mic, utterance_wav, tmp_path):
    from agent.app import start_interruptible

    env, feeder, _ = alsa_mic
    proc = start_interruptible([SHOWME, "listen", "--device", DEVICE, "--no-speak", "--store", str(tmp_path / "c.db")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        for line in proc.stderr:  # the device is open: feed it in the format listen opened it with
            m = re.match(rf"listening on {DEVICE} \((\d+) Hz, (\d) channels?, resampled to 16000 Hz mono", line)
            if m:
                feeder.rate, feeder.channels = int(m[1]), int(m[2])
                feeder.speech = device_pcm(utterance_wav("move the red block around the green block"),
                                           feeder.rate, feeder.channels)
                feeder.go.set()
                break
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert feeder.go.is_set()
    rc, out, err, child = interrupt(proc, "agent: ")
    assert rc == 0, err[-3000:]  # listen stops at Ctrl-C as documented
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-3000:]
    assert "agent: Can you show me what around means?" in out, out
    assert gone(child), f"the Vosk child {child} outlived `showme listen`"
