"""Test helper (not shipped): a person at showme's browser page, through Playwright.

Reads the page's own state (`window.showme`, agent/web/static/app.js) to know when the agent has
answered, and acts only as a person does: typing, clicking the buttons, dragging a block with the
mouse, holding the talk button while Chromium's fake microphone plays a WAV file.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path
from typing import Any

TURN_TIMEOUT_MS = 90_000
"""How long the page may wait for the agent (a performance under load takes a while)."""

SCREENSHOTS_ENV = "SHOWME_UPDATE_SCREENSHOTS"
"""Set to 1 to copy the screenshots of the browser tests to docs/web/ (the README shows them)."""

DOCS_WEB = Path(__file__).resolve().parent.parent / "docs" / "web"


class PageUser:
    """A person at the page in one tab."""

    def __init__(self, page: Any, shots: Path | None = None) -> None:
        self.page = page
        self.shots = shots
        self.errors: list[str] = []
        page.on("pageerror", lambda err: self.errors.append(str(err)))

    def state(self, expr: str) -> Any:
        return self.page.evaluate(f"window.showme.{expr}")

    def wait(self, condition: str, timeout_ms: int = TURN_TIMEOUT_MS) -> None:
        """Wait until the JavaScript `condition` (over `s` = window.showme) holds."""
        self.page.wait_for_function(f"(() => {{ const s = window.showme; return {condition}; }})()",
                                    timeout=timeout_ms)

    def open(self, url: str) -> None:
        self.page.goto(url)
        self.wait("s.connected && s.sessionId && s.shown", 30_000)

    def n_agent_turns(self) -> int:
        return self.state("turns.filter(t => t.who === 'agent').length")

    def last_agent_text(self) -> str:
        return self.state("turns.filter(t => t.who === 'agent').slice(-1)[0].text")

    def type(self, text: str) -> None:
        self.page.fill("#text", text)
        self.page.press("#text", "Enter")

    def screenshot(self, name: str) -> Path | None:
        """The whole page as `name`.png in the test's folder (and in docs/web/ when asked)."""
        if self.shots is None:
            return None
        path = self.shots / f"{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        if os.environ.get(SCREENSHOTS_ENV) == "1":
            DOCS_WEB.mkdir(parents=True, exist_ok=True)
            shutil.copy(path, DOCS_WEB / path.name)
        return path

    # --- the table --------------------------------------------------------------------------

    def block(self, obj: str) -> dict:
        return self.state(f"shown.objects.find(o => o.id === {obj!r})")

    def page_point(self, x: float, y: float) -> tuple[float, float]:
        """Where the table point (x, y) (metres) is on the page, by the drawing's own mapping."""
        return tuple(self.page.evaluate(f"""(() => {{
            const c = document.getElementById('table'); const r = c.getBoundingClientRect();
            const [tw, th] = window.showme.table; const m = 26 * (window.devicePixelRatio || 1);
            const s = Math.min((c.width - 2 * m) / tw, (c.height - 2 * m) / th);
            return [r.left + (c.width / 2 + {x} * s) * r.width / c.width,
                    r.top + (c.height / 2 - {y} * s) * r.height / c.height]; }})()"""))

    def drag_around(self, theme: str, landmark: str, *, turns: float = 1.0, clockwise: bool = True,
                    seconds: float = 4.0, steps: int = 80, halfway: str | None = None) -> None:
        """Press on `theme`, lead it round `landmark` at its present distance, let go (a screenshot
        named `halfway` half-way round)."""
        a, b = self.block(theme), self.block(landmark)
        r = math.hypot(a["x"] - b["x"], a["y"] - b["y"])
        a0 = math.atan2(a["y"] - b["y"], a["x"] - b["x"])
        sign = -1.0 if clockwise else 1.0
        mouse = self.page.mouse
        mouse.move(*self.page_point(a["x"], a["y"]))
        mouse.down()
        t0 = time.monotonic()
        for i in range(1, steps + 1):
            angle = a0 + sign * 2 * math.pi * turns * i / steps
            mouse.move(*self.page_point(b["x"] + r * math.cos(angle), b["y"] + r * math.sin(angle)))
            time.sleep(max(0.0, t0 + seconds * i / steps - time.monotonic()))
            if halfway and i == steps // 2:
                self.screenshot(halfway)
        mouse.up()

    def touch_drag(self, start: tuple[float, float], end: tuple[float, float], *, seconds: float = 1.0,
                   steps: int = 20) -> None:
        """A finger from the table point `start` to `end` (real touch input through the DevTools
        protocol: the page sees touch pointer events, as on a tablet)."""
        cdp = self.page.context.new_cdp_session(self.page)
        points = [self.page_point(start[0] + (end[0] - start[0]) * i / steps, start[1] + (end[1] - start[1]) * i / steps)
                  for i in range(steps + 1)]
        cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [{"x": points[0][0], "y": points[0][1]}]})
        for px, py in points[1:]:
            time.sleep(seconds / steps)
            cdp.send("Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": [{"x": px, "y": py}]})
        cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
        cdp.detach()

    # --- answering ----------------------------------------------------------------------------

    def question_open(self) -> bool:
        """A yes/no question, or the "which part is wrong?" follow-up of a grouped one, waits."""
        return self.page.evaluate("(() => { const s = window.showme; return s.expects === 'yes_no' || "
                                  "(s.expects !== 'none' && !!s.question && s.question.kind === 'which'); })()")

    def answer_questions(self, answer: Any, *, max_questions: int = 12, which_shot: str | None = None) -> list[str]:
        """While a question is open: `answer(question_text, n_answered, question)` -> the button's text
        (yes, no, I don't know, that's enough), clicked; for a "which part is wrong?" question a list
        of the wrong parts' numbers (1-based), each clicked in the panel, then Send. The questions
        asked, in order (a screenshot named `which_shot` of the first panel with its parts clicked)."""
        asked: list[str] = []
        while self.question_open() and len(asked) < max_questions:
            text = self.last_agent_text()
            question = self.state("question")
            asked.append(text)
            n = self.n_agent_turns()
            choice = answer(text, len(asked) - 1, question)
            if isinstance(choice, str):
                self.page.click(f'#answers:not([hidden]) button[data-say="{choice}"], '
                                f'#which:not([hidden]) button[data-say="{choice}"]')
            else:
                self.pick_parts(choice, shot=which_shot)
                which_shot = None
            self.wait(f"s.turns.filter(t => t.who === 'agent').length > {n} && "
                      f"(s.expects === 'none' || s.turns.slice(-1)[0].who === 'agent')")
            self.wait("s.expects !== 'none' || s.playing || s.state === 'idle'")
        return asked

    def pick_parts(self, numbers: list[int], shot: str | None = None) -> None:
        """Click the parts `numbers` (1-based, a part clicked twice is clicked off again) in the
        "which part is wrong?" panel, then Send (a screenshot named `shot` just before)."""
        for k in numbers:
            self.page.click(f'#which-parts button[data-part="{k}"]')
        if shot:
            self.screenshot(shot)
        self.page.click("#which-send")

    # --- talking ------------------------------------------------------------------------------

    def talk(self, wav: Path, mic_file: Path, *, tail_s: float = 0.6) -> None:
        """Hold the talk button while the fake microphone plays `wav` (copied to `mic_file`, the
        file Chromium was started with: it reads it afresh each time the page opens the microphone
        while no other capture of the page is open)."""
        import soundfile as sf

        shutil.copy(wav, mic_file)
        info = sf.info(str(wav))
        box = self.page.locator("#talk").bounding_box()
        self.page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        self.page.mouse.down()
        time.sleep(info.frames / info.samplerate + tail_s)
        self.page.mouse.up()

    def talk_and_again(self, wav: Path, next_wav: Path, mic_file: Path, until: str, *, tail_s: float = 0.6,
                       timeout_ms: int = TURN_TIMEOUT_MS) -> tuple[str, int] | None:
        """Hold the space bar while `wav` plays and on until the JavaScript `until` holds (the agent's
        next question, come while the person still holds); then let go and press again in the same
        instant (the page gets both key events in one task, so the first press is still closing) and
        say `next_wav`. The agent's last turn and its number of turns then; None, and let go, when
        `until` does not come to hold."""
        import soundfile as sf

        shutil.copy(wav, mic_file)
        info = sf.info(str(wav))
        self.page.evaluate("document.activeElement && document.activeElement.blur()")
        self.page.keyboard.down("Space")
        self.wait("s.talks.length && s.talks.slice(-1)[0].chunks > 0", 30_000)  # open: it has read the file
        shutil.copy(next_wav, mic_file)
        time.sleep(info.frames / info.samplerate + tail_s)
        try:
            self.wait(until, timeout_ms)
        except Exception:
            self.page.keyboard.up("Space")
            return None
        then = (self.last_agent_text(), self.n_agent_turns())
        self.page.evaluate("""(() => {
            document.dispatchEvent(new KeyboardEvent('keyup', { code: 'Space', bubbles: true }));
            document.dispatchEvent(new KeyboardEvent('keydown', { code: 'Space', bubbles: true })); })()""")
        info = sf.info(str(next_wav))
        time.sleep(info.frames / info.samplerate + tail_s)
        self.page.keyboard.up("Space")
        return then


def silence(path: Path, seconds: float = 0.5) -> Path:
    """A WAV of silence: what the fake microphone plays before anything is said."""
    import numpy as np
    import soundfile as sf

    sf.write(str(path), np.zeros(int(16000 * seconds), dtype=np.int16), 16000, subtype="PCM_16")
    return path
