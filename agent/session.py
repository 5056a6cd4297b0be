"""One conversation: user inputs in, agent acts out (DESIGN.md section 3, the paper's section 4).

Pure of transport: no zenoh, no threads, no clocks. The outside things a session needs come
in as arguments: `parse(text, expects)` (nlu.parse.Parser.parse), a concept `store`
(agent.store.ConceptStore or anything with get/put/names/forget/update_hierarchy), a
`performer(concept, scene, binding) -> result with .ok and .message` (agent.perform.perform
bound to a world; None: the agent says it cannot perform yet), the scene, and `rng`.

Every input returns a `Reply`: the acts to publish on dialogue/turn/<sid>, in order, and the
transitions of the state machine (agent.dialogue) to publish on dialogue/state/<sid>. The
last act of every reply expects something (utterance, yes_no, demonstration); acts before
it expect none. Inputs the current state does not take become a polite reply, never an
exception.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from agent.core.concepts import DYNAMIC_ROLES, Concept, Demonstration, DemoError, set_binding, set_members
from agent.core.learner import Lesson, finish, start_lesson
from agent.core.patterns import Mined
from agent.core.preprocess import preprocess
from agent.core.scoring import concept_implies
from agent.dialogue import Act, Event, Expects, InvalidTransition, State, next_state
from agent.typed import ADJACENT_BLOCKS, Slide, Square, Typist, TypedMoveError, beside
from nlg import replies
from nlg.explain import Seen, motion_words, scene_words, summary, where
from nlg.questions import (gloss, group_question, names_for, not_needed, noun_phrase, question, spoken_parts,
                           statement, which_part)
from nlu import lexicon as lx
from nlu.answers import Answer, skips
from nlu.parse import Command, Move, Request, Unknown
from nlu.parts import parse_parts
from nlu.refer import Ambiguous, Missing, RefExpr, Resolved, ResolvedSet, SceneObject, resolve
from sim.scene import PALETTE, Scene, SceneError, random_scene

_LOGGER = logging.getLogger(__name__)

STEP_BLOCKS = 2.0
"""A typed move 'to the north of the green block' puts the block this many block sizes from the landmark."""



def _along(here: np.ndarray, there: np.ndarray, distance: float) -> np.ndarray:
    """The point `distance` from `there` on the way to `here` (where 'near the green block' puts a block)."""
    away = here - there
    norm = float(np.linalg.norm(away))
    unit = away / norm if norm > 1e-9 else np.array([0.0, -1.0])
    return there + unit * distance


class Performer(Protocol):
    """Performs a learned concept in a scene: agent.perform.perform bound to a world and an rng."""

    def __call__(self, concept: Concept, scene: Scene, binding: Mapping[str, str]) -> Any: ...


@dataclass(frozen=True, slots=True, eq=False)
class Understood:
    """A demonstration as the agent understood it (published on dialogue/understood/<sid>)."""

    concept: str
    """The concept it is learning."""
    demo: Demonstration
    """The demonstration received, with the request's roles bound."""
    keyframes: Demonstration
    """What mining saw: agent.core.preprocess's smoothed key frames."""


@dataclass(frozen=True, slots=True, eq=False)
class Placed:
    """Where a typed demonstration begins, once the person said so ('first put the red block to the
    north of the blue block'; published on dialogue/setup/<sid>): the table as the recording will
    start, before any move."""

    concept: str
    """The concept being shown."""
    scene: Scene
    """Every block where the demonstration begins."""
    placed: tuple[str, ...]
    """The blocks put there by the person's words (none: the last one was taken back, 'undo')."""


@dataclass(frozen=True, slots=True)
class Performed:
    """What a performance did (published on dialogue/performance/<sid>)."""

    concept: str
    """The concept performed."""
    binding: Mapping[str, str]
    """Its roles to block ids."""
    result: Any
    """The performer's result (agent.perform.PerformResult: ok, message, plan, execution), or None
    when the performer failed before it could say."""
    ok: bool
    """Whether it went well."""
    message: str
    """What went right or wrong."""


@dataclass(frozen=True, slots=True, eq=False)
class Recalled:
    """The latest performance of a restored session (Session.last_result after `restore`): what
    "what did you do?" and the pictures need. The plan and the check are not kept in a snapshot."""

    ok: bool
    """Whether it went well."""
    message: str
    """What went right or wrong."""
    execution: Any = None
    """sim.executor.Execution: the action as executed, or None when nothing was done."""


@dataclass(frozen=True, slots=True)
class AgentAct:
    """One agent turn (published as messages.DialogueTurn)."""

    text: str
    """What the agent says."""
    act: Act
    """The dialogue act."""
    expects: Expects = Expects.NONE
    """What the agent waits for after it."""
    question: dict[str, Any] | None = None
    """For ask_confirm: the pattern asked about (template, feature, roles, op, value, binding, confidence)."""
    record: Understood | Performed | Placed | None = None
    """What the agent understood or did, for clients to draw and check: published just before this turn."""


@dataclass(frozen=True, slots=True)
class Transition:
    """One step of the state machine (published as messages.DialogueState)."""

    previous: State
    """The state before."""
    state: State
    """The state after."""
    event: Event
    """What caused it."""


@dataclass(frozen=True, slots=True)
class Reply:
    """What one input produced."""

    acts: tuple[AgentAct, ...] = ()
    """Agent turns, in order."""
    transitions: tuple[Transition, ...] = ()
    """State changes, in order."""

    @property
    def texts(self) -> list[str]:
        return [a.text for a in self.acts]


@dataclass
class _Pending:
    """The request being worked on: what to learn or do, and with which objects."""

    concept: str
    roles: tuple[str, ...]
    binding: dict[str, str]
    verb: str | None
    path: str | None
    manner: str | None
    parent: str | None = None
    dynamic: bool = False
    """A multi-object goal ('stack the blocks'): learned with the paper's dynamic binding
    (last_moved, next_moved); `binding` then names the set's members (set_binding)."""
    shape: str | None = None
    """The goal's shape ('row', 'stack'), for the confirmation wording."""


@dataclass
class _Out:
    acts: list[AgentAct] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)

    record: Understood | Performed | Placed | None = None
    """Goes out with the next act said."""

    def say(self, text: str, act: Act, expects: Expects = Expects.NONE, question: dict | None = None) -> None:
        self.acts.append(AgentAct(text, act, expects, question, self.record))
        self.record = None

    def reply(self) -> Reply:
        return Reply(tuple(self.acts), tuple(self.transitions))


NEW_WORD_LETTERS = 24
"""A new word to be taught is at most this long (and at least 3 letters): a longer 'word' is a
key held down, a shorter one a slip ('the rd block'), not a name."""


def _new_words(found: Sequence[str], slips: bool = False) -> bool:
    """Whether unknown words of a request are new words to learn ("wiggle the red block", "move
    it in a zigzag toward the green block": the demonstration shows what they mean), not a typing
    slip of a word the agent knows ("aroudn": it asks whether "around" was meant) or no word at all.
    With `slips`, words that look like slips count too (the person said them again after "Did you
    mean ...?": "bounce" is no slip of "once")."""
    from nlu.slips import looks_like

    return bool(found) and all(w.isalpha() and 3 <= len(w) <= NEW_WORD_LETTERS and (slips or looks_like(w) is None)
                               for w in found)


def scene_objects(scene: Scene) -> tuple[SceneObject, ...]:
    """The scene as reference resolution sees it."""
    return tuple(SceneObject(id=b.id, colour=b.colour, x=b.position[0], y=b.position[1]) for b in scene.objects)


def rearranged(scene: Scene, rng: np.random.Generator) -> Scene:
    """The same blocks at new random places (a new situation to perform in); the scene itself
    when its blocks are not one per palette colour (random_scene names blocks by colour)."""
    ids = scene.ids
    if not ids or any(b.id != b.colour or b.colour not in PALETTE for b in scene.objects):
        return scene
    try:
        new = random_scene(rng, len(ids), table_size=scene.table.size, block_size=scene.block_size,
                           min_gap=2 * scene.block_size, margin=3 * scene.block_size, colours=list(ids))
    except SceneError:
        return scene
    by_id = {b.id: b for b in new.objects}  # keep the scene's order: "the red one or the blue one"
    return new.with_objects(by_id[i] for i in ids)


def left_as(scene: Scene, result: Any) -> Scene:
    """The scene as a performance left it: each block it moved where its execution (or, when the
    action itself never ran, its setup moves) ended, turned as it ended; `scene` itself when
    nothing was executed or the end is no scene of blocks resting on the table (a stack)."""
    ran = getattr(result, "execution", None) or getattr(result, "setup", None)
    pos = getattr(ran, "pos", None)
    if pos is None or len(pos) == 0:
        return scene
    index = {o: k for k, o in enumerate(ran.objects)}
    yaw = getattr(ran, "yaw", None)
    try:
        return scene.with_objects([
            b.moved(*pos[-1][index[b.id]], None if yaw is None else float(yaw[-1][index[b.id]]))
            if b.id in index else b for b in scene.objects])
    except (SceneError, ValueError, TypeError):
        return scene


_CARDIR_VEC = {d: (math.sin(math.radians(a)), math.cos(math.radians(a)))
               for d, a in zip(("n", "ne", "e", "se", "s", "sw", "w", "nw"), range(0, 360, 45))}


class Session:
    """One conversation's state; `handle_text`, `handle_demo` and `timeout` return Replies."""

    def __init__(self, sid: str, *, parse: Callable[..., Any], store: Any, scene: Scene,
                 performer: Performer | None = None, rng: np.random.Generator | None = None) -> None:
        self.sid = sid
        self.parse = parse
        self.store = store
        self.scene = scene
        self.performer = performer
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.state = State.IDLE
        self.turn = 0
        """Inputs handled so far; a timer carrying an older turn is stale."""
        self.n_acts = 0
        self.pending: _Pending | None = None
        self.lesson: Lesson | None = None
        self.current: Mined | None = None
        self.group: list[Mined] = []
        """The parts of the grouped question asked now ([] when one pattern is asked)."""
        self.which = False
        """The agent asked which part of the grouped question is wrong and waits for the answer."""
        self.more_of: str | None = None
        """The concept a further demonstration is for ("here is another one")."""
        self.further: dict[str, Any] | None = None
        """"Here is another one" while questions were asked: the demonstrations so far and what the
        answers settled (pattern documents under "known" and "known_false"), joined with the next
        demonstration's lesson."""
        self.known_false: list[Any] = []
        """What the lesson under way was told is false before it began (patterns)."""
        self.text = ""
        """The utterance being handled (the parts of a grouped question are named in it)."""
        self.request_text = ""
        """The words of the last request taken (what "no, I said around the green block" puts right
        while its demonstration is awaited: nlu.correct)."""
        self.asked_block: tuple[str, str] | None = None
        """(the request, the words of its block) after "Which block do you mean, the red one or ...?":
        the next utterance may name the block alone ("the red one")."""
        self.offered_words: tuple[str, ...] | None = None
        """Unknown words last taken for typing slips ("Did you mean "once"?"): the same words said
        again in the next request are meant, and are learned as new words ("bounce")."""
        self.answers: list[dict[str, Any]] = []
        self.typist: Typist | None = None
        """The typed moves of the demonstration under way (agent.typed), or None."""
        self.last_mover: str | None = None
        self.last_landmark: str | None = None
        self.last_mentioned: str | None = None
        self.last_move_relative: bool | None = None
        """Whether the last move of the demonstration under way was said relative to a block ("to
        the east of the blue block", "now to its north") rather than as a step ("two blocks up");
        None before its first move. The speech adapter hears the next move in its light."""
        self.last_done: _Pending | None = None
        self.emit: Callable[[Reply], None] | None = None
        """Set by the transport: what is said before a long step (performing) is handed to it at
        once instead of with the rest of the reply."""
        self.may_teach = True
        """Whether this conversation may add or forget concepts (under the secure profile: only a
        teaching session, opened on dialogue/teach/<owner>)."""
        self.last_demo: Demonstration | None = None
        """The demonstration of the latest lesson (for pictures: showme chat draws it)."""
        self.n_demos = 0
        """Demonstrations taken so far (a new one has a new number)."""
        self.last_result: Any = None
        """What the performer returned for the latest performance (plan, execution, check), or None."""
        self.n_performed = 0
        """Performances so far."""
        self.n_placed = 0
        """Typed lines that put blocks where the demonstration begins (a chat draws the table each time)."""
        self.n_looked = 0
        """How many times the person asked what the agent sees (a chat draws the scene each time)."""
        self._docs: dict[str, tuple[Any, Any]] = {}
        """The snapshot's documents of the last demonstration and performance, with what they were made
        of (made once each: a snapshot is written after every turn)."""

    # --- the machine ------------------------------------------------------------------------

    def _go(self, out: _Out, event: Event) -> None:
        state = next_state(self.state, event)
        out.transitions.append(Transition(self.state, state, event))
        self.state = state

    @property
    def expects(self) -> Expects:
        """What the agent waits for in its current state."""
        if self.state is State.VERIFYING and self.which:
            return Expects.UTTERANCE  # "which part is wrong?": the parts by number or in words
        return {State.AWAIT_DEMO: Expects.DEMONSTRATION, State.RECORDING: Expects.DEMONSTRATION,
                State.VERIFYING: Expects.YES_NO}.get(self.state, Expects.UTTERANCE)

    def _finish_reply(self, out: _Out) -> Reply:
        reply = out.reply()
        self.n_acts += len(reply.acts)
        return reply

    def _flush(self, out: _Out) -> None:
        """Hand the acts and transitions so far to `emit` now (the announcement before a performance)."""
        if self.emit is not None and (out.acts or out.transitions):
            self.emit(self._finish_reply(out))
            out.acts.clear()
            out.transitions.clear()

    # --- inputs -----------------------------------------------------------------------------

    def handle_text(self, text: str) -> Reply:
        """One user utterance."""
        self.turn += 1
        out = _Out()
        text = str(text).strip()
        if not text:
            out.say(replies.not_understood(), Act.INFORM, self.expects)
            return self._finish_reply(out)
        self.text = text
        parsed = self.parse(text, expects=self.expects.value)
        asked, self.asked_block = self.asked_block, None
        if asked is not None and isinstance(parsed, Unknown) and not parsed.unknown_words:
            # the answer to "Which block do you mean?" ("the red one"): the request with those words for the block
            again = self.parse(re.sub(rf"\b{re.escape(asked[1])}\b", lambda _: text, asked[0], count=1),
                               expects=self.expects.value)
            if isinstance(again, Request):
                parsed = again
        try:
            self._dispatch(parsed, out)
        except InvalidTransition as err:  # a bug in dispatch: still a polite reply
            _LOGGER.warning("session %s: %s", self.sid, err)
            out.say(replies.not_now(self.state.value, self._prompt_text()), Act.ERROR, self.expects)
        return self._finish_reply(out)

    def handle_demo(self, demo: Demonstration) -> Reply:
        """A whole recorded demonstration (demo/<sid>, /demo FILE)."""
        self.turn += 1
        out = _Out()
        if self.state not in (State.AWAIT_DEMO, State.RECORDING) or self.pending is None:
            out.say("I am not waiting for a demonstration right now. Ask me to do something first.",
                    Act.ERROR, self.expects)
            return self._finish_reply(out)
        binding = self._demo_binding(demo)
        if binding is None:
            if self.pending.dynamic:
                self._unusable(out, f"it shows {demo.n_objects} block{'s' if demo.n_objects != 1 else ''}; "
                               "a set needs at least two")
            else:
                self._unusable(out, f"it does not show {', '.join(noun_phrase(o) for o in self.pending.binding.values())}")
            return self._finish_reply(out)
        if self.state is State.AWAIT_DEMO:
            self._go(out, Event.DEMO_STARTED)
        self.typist = None
        demo = demo.with_binding(binding)
        self._start_verifying(out, demo)
        return self._finish_reply(out)

    def handle_bad_demo(self, reason: str) -> Reply:
        """A recording arrived that cannot be read as a demonstration (the reason says why)."""
        self.turn += 1
        out = _Out()
        if self.state not in (State.AWAIT_DEMO, State.RECORDING) or self.pending is None:
            out.say(f"I am not waiting for a demonstration right now, and that one cannot be used: {reason}",
                    Act.ERROR, self.expects)
        else:
            self._unusable(out, reason)
        return self._finish_reply(out)

    def timeout(self, turn: int) -> Reply:
        """The wait for the user's turn after `turn` ran out; stale (an older turn) or idle: nothing."""
        out = _Out()
        if turn != self.turn or self.state is State.IDLE:
            return out.reply()
        self._reset()
        self._go(out, Event.TIMEOUT)
        out.say(replies.timed_out(), Act.INFORM, Expects.UTTERANCE)
        return self._finish_reply(out)

    # --- dispatch ---------------------------------------------------------------------------

    def _dispatch(self, parsed: Any, out: _Out) -> None:
        if isinstance(parsed, Command):
            if self._global_command(parsed, out):
                return
        handler = {State.IDLE: self._idle, State.AWAIT_DEMO: self._await_demo, State.RECORDING: self._recording,
                   State.VERIFYING: self._verifying}.get(self.state)
        if handler is None:  # performing is synchronous: no input arrives there
            out.say(replies.not_now(self.state.value, "I am busy."), Act.ERROR, Expects.UTTERANCE)
            return
        handler(parsed, out)

    def _global_command(self, cmd: Command, out: _Out) -> bool:
        """Commands that work in every state; True when handled."""
        if cmd.kind == "cancel":
            if self.state is State.IDLE:
                out.say("There is nothing to cancel.", Act.INFORM, Expects.UTTERANCE)
            else:
                self._reset()
                self._go(out, Event.CANCEL)
                out.say(replies.cancelled(), Act.INFORM, Expects.UTTERANCE)
            return True
        learning = self.pending.concept if self.pending is not None and self.state is not State.IDLE else None
        if cmd.kind == "list":
            names = self.store.names()
            parents = {n: (c.parent if (c := self.store.get(n)) else None) for n in names}
            out.say(replies.know(names, parents, learning if learning not in names else None), Act.EXPLAIN,
                    Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind == "explain":
            name = self._stored_name(cmd.concept or cmd.arg or "")
            concept = self.store.get(name) if name else None
            if concept is None and name and name == learning:  # the word being taught right now
                told = [] if self.lesson is None else [m.pattern for m in self.lesson.queue.confirmed]
                out.say(replies.learning_now(name, self.state.value, told, names_for(self.pending.binding)),
                        Act.EXPLAIN, Expects.NONE)
            elif concept is None and self.state is State.VERIFYING:  # "what do you mean by stationary?"
                out.say(self._clarify(), Act.EXPLAIN, Expects.NONE)
            elif concept is None:
                out.say(replies.not_known(name or "that"), Act.EXPLAIN, Expects.NONE)
            else:
                out.say(replies.explain(concept), Act.EXPLAIN, Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind == "forget":
            name = self._stored_name(cmd.concept or cmd.arg or "")
            if not self.may_teach:
                out.say(replies.not_allowed_to_forget(), Act.INFORM, Expects.NONE)
            elif name and self.store.forget(name):
                self.store.update_hierarchy(concept_implies)
                out.say(replies.forgotten(name), Act.INFORM, Expects.NONE)
            else:
                out.say(replies.not_known(name or "that"), Act.INFORM, Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind == "help":
            pending = self.pending
            asking = ("which" if self.which else "group") if self.group else "pattern"
            out.say(replies.help_text(self.state.value, self._example_names(),
                                      pending.concept if pending is not None else None, asking),
                    Act.INFORM, Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind == "greet":
            out.say(replies.greeting(self.state is State.IDLE), Act.INFORM, Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind in ("thanks", "praise", "bye"):
            text = {"thanks": replies.thanks, "praise": lambda: replies.praised(self.last_done is not None or self.last_result is not None),
                    "bye": lambda: replies.goodbye(self.state is State.IDLE)}[cmd.kind]()
            out.say(text, Act.INFORM, Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind == "scene":
            out.say(self._scene_words(cmd.ref), Act.INFORM, Expects.NONE)
            self.n_looked += 1
            self._reprompt(out)
            return True
        if cmd.kind == "recap":
            out.say(self._recap(), Act.EXPLAIN, Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind == "clarify":
            out.say(self._clarify(), Act.EXPLAIN, Expects.NONE)
            self._reprompt(out)
            return True
        if cmd.kind == "undo":
            if self.state in (State.AWAIT_DEMO, State.RECORDING):
                self._take_back(out)
            else:
                out.say(replies.nothing_to_undo(False), Act.INFORM, Expects.NONE)
                self._reprompt(out)
            return True
        return False

    def _take_back(self, out: _Out) -> None:
        """'undo' in a typed demonstration: the last move is forgotten, its block put back."""
        was_move = self.typist is not None and bool(self.typist.slides)
        slide = self.typist.take_back() if self.typist is not None else None
        if slide is None:
            out.say(replies.nothing_to_undo(True), Act.ASK_DEMO, Expects.DEMONSTRATION)
            return
        if not was_move:  # where the demonstration begins, taken back
            self.n_placed += 1
            out.record = self._placed()
            self.last_mover = self.typist.placed[-1].mover if self.typist.placed else None
            self.last_mentioned = slide.mover
            before = any(p.mover == slide.mover for p in self.typist.placed)
            out.say(replies.unplaced(noun_phrase(slide.mover), before), Act.INFORM, Expects.DEMONSTRATION)
            return
        slides = self.typist.slides
        placed = self.typist.placed
        self.last_mover = slides[-1].mover if slides else (placed[-1].mover if placed else None)
        self.last_mentioned = slide.mover
        out.say(replies.undone(len(slides), noun_phrase(slide.mover)), Act.INFORM, Expects.DEMONSTRATION)

    def _placed(self) -> Placed:
        """The table where the typed demonstration begins (agent.typed.Typist.start)."""
        start = self.typist.start
        scene = self.scene.with_objects([b.moved(float(start[b.id][0]), float(start[b.id][1])) if b.id in start else b
                                         for b in self.scene.objects])
        return Placed(self.pending.concept if self.pending else "", scene,
                      tuple(dict.fromkeys(p.mover for p in self.typist.placed)))

    def _seen(self) -> list[Seen]:
        """The blocks as they stand now: where the typed moves so far put them, during a typed demonstration."""
        at = self.typist.positions if self.typist is not None and (self.typist.slides or self.typist.placed) else {}
        return [Seen(b.id, b.colour, *(at.get(b.id, b.position))) for b in self.scene.objects]

    def scene_now(self) -> Scene:
        """The scene with the blocks where they stand now (during typed moves, where the moves put them)."""
        at = {o.id: (o.x, o.y) for o in self._seen()}
        return self.scene.with_objects([dataclasses.replace(b, position=at[b.id]) for b in self.scene.objects])

    def _scene_words(self, ref: RefExpr | None) -> str:
        """'what blocks are there?', 'where is the red block?'."""
        seen = self._seen()
        table, size = tuple(self.scene.table.size), self.scene.block_size
        if ref is None:
            return scene_words(seen, table, size)
        res = resolve(ref, [SceneObject(o.id, o.colour, o.x, o.y) for o in seen], last_mentioned=self.last_mentioned)
        if isinstance(res, (Ambiguous, Missing)):
            return res.question
        ids = res.ids if isinstance(res, ResolvedSet) else (res.id,)
        return " ".join(where(next(o for o in seen if o.id == i), seen, table, size) for i in ids)

    def _recap(self) -> str:
        """'what did you do?': the last performance in words, and whether it matched."""
        done, result = self.last_done, self.last_result
        if done is None or result is None:
            return replies.nothing_done_yet(self.state.value, self.pending.concept if self.pending else None)
        action = self._action(done)
        execution = getattr(result, "execution", None)
        motion = None
        theme, landmark = done.binding.get("theme"), done.binding.get("landmark")
        if execution is not None and theme is not None:
            try:
                traj = execution.to_demonstration(dict(done.binding))
                path = traj.pos[:, traj.index(theme)]
                other = traj.pos[:, traj.index(landmark)] if landmark in traj.objects else None
                motion = motion_words(theme, landmark if other is not None else None, path, other, traj.block_size)
            except (DemoError, ValueError) as err:
                _LOGGER.warning("session %s: cannot describe the performance: %s", self.sid, err)
        return replies.recap(action, bool(getattr(result, "ok", False)), str(getattr(result, "message", "") or ""),
                             motion, done.concept, acted=execution is not None)

    def _clarify(self) -> str:
        """'what do you mean?': the question under way in plain words, part by part, and how to answer it."""
        if self.state is not State.VERIFYING or self.current is None or self.pending is None:
            action = self._action(self.pending) if self.pending is not None else None
            return replies.clarify_nothing(self.state.value, action)
        names = names_for(self.pending.binding)
        patterns = [m.pattern for m in self.group] if self.group else [self.current.pattern]
        kind = ("which" if self.which else "group") if self.group else "pattern"
        parts = [(text, gloss(patterns[ks[0]], names) if len(ks) == 1 else None)
                 for text, ks in spoken_parts(patterns, names)]
        return replies.clarify(kind, self.pending.concept, self._action(self.pending), parts)

    def _prompt_text(self) -> str:
        if self.state is State.VERIFYING and self.current is not None and self.pending is not None:
            return self._question()[0]
        if self.state in (State.AWAIT_DEMO, State.RECORDING) and self.pending is not None:
            if self.typist is not None and (self.typist.slides or self.typist.placed):  # typed moves under way: go on
                return replies.next_move(len(self.typist.slides))
            return replies.ask_demo(self.pending.concept)
        return "What would you like me to do?"

    def _reprompt(self, out: _Out) -> None:
        """After an aside (explain, list...), say again what the agent waits for; in idle, nothing more."""
        if self.state is State.VERIFYING and self.current is not None:
            self._ask(out)
        elif self.state in (State.AWAIT_DEMO, State.RECORDING):
            out.say(self._prompt_text(), Act.ASK_DEMO, Expects.DEMONSTRATION)
        else:
            last = out.acts.pop()
            out.say(last.text, last.act, Expects.UTTERANCE, last.question)

    # --- idle -------------------------------------------------------------------------------

    def _idle(self, parsed: Any, out: _Out) -> None:
        if isinstance(parsed, Request):
            self.request_text = self.text
            self._request(parsed, out)
        elif isinstance(parsed, Command) and parsed.kind == "again":
            if self.last_done is None:
                out.say(replies.nothing_to_repeat(), Act.INFORM, Expects.UTTERANCE)
                return
            concept = self.store.get(self.last_done.concept)
            if concept is None:
                out.say(replies.not_known(self.last_done.concept), Act.INFORM, Expects.UTTERANCE)
                return
            self.pending = self.last_done
            self._go(out, Event.AGAIN)
            self._perform(out, concept)
        elif isinstance(parsed, Command) and parsed.kind == "another":
            self._another(out)
        elif isinstance(parsed, Command) and parsed.kind in ("enough", "done"):
            out.say(replies.nothing_to_finish(parsed.kind, self._scene_names()), Act.INFORM, Expects.UTTERANCE)
        elif isinstance(parsed, Move) and not parsed.is_done and parsed.verb is not None:
            out.say(replies.move_outside_lesson(self._scene_names()), Act.INFORM, Expects.UTTERANCE)
        elif isinstance(parsed, Answer) and parsed.kind in ("yes", "no", "unknown"):
            out.say(replies.no_question_open(), Act.INFORM, Expects.UTTERANCE)
        elif isinstance(parsed, Unknown) and parsed.unknown_words:
            out.say(replies.unknown_words(parsed.unknown_words), Act.INFORM, Expects.UTTERANCE)
        else:
            out.say(replies.not_understood(), Act.INFORM, Expects.UTTERANCE)

    def _another(self, out: _Out) -> None:
        """"Here is another one": a further demonstration of the concept just learned or done;
        the patterns that do not hold in both are dropped and only what is left is asked."""
        done = self.last_done
        concept = self.store.get(done.concept) if done is not None else None
        if concept is None or not concept.demos:
            out.say("Another demonstration of what? Ask me to do something first, and I will ask you to show me.",
                    Act.INFORM, Expects.UTTERANCE)
            return
        self.pending = _Pending(concept=done.concept, roles=done.roles, binding=dict(done.binding), verb=done.verb,
                                path=done.path, manner=done.manner, parent=concept.parent, dynamic=done.dynamic,
                                shape=done.shape)
        self.more_of = concept.name
        self._reset_demo()
        self._go(out, Event.UNKNOWN_CONCEPT)
        out.say(f"Go ahead: show me {replies.words(concept.name)} once more.", Act.ASK_DEMO, Expects.DEMONSTRATION)

    def _another_now(self, out: _Out) -> None:
        """"Here is another one" while questions are asked: the questions wait for a further
        demonstration; what the answers settled stays settled, and the lesson that follows asks
        only about what both demonstrations show and no answer has settled yet."""
        lesson, queue = self.lesson, self.lesson.queue
        confirmed = [*lesson.known, *(m.pattern for m in queue.confirmed)]
        rejected = [*self.known_false, *(m.pattern for m in queue.rejected)]
        self.further = {"demos": [d.to_json() for d in lesson.demos],
                        "known": [p.to_json() for p in dict.fromkeys(confirmed)],
                        "known_false": [p.to_json() for p in dict.fromkeys(rejected)]}
        self.answers = [{**a, "earlier": True} for a in self.answers]  # kept for the record, not replayed
        self.lesson, self.current, self.group, self.which = None, None, [], False
        self._reset_demo()
        self._go(out, Event.AGAIN)
        told = " I will keep what you have told me so far." if self.answers else ""
        out.say(f"Go ahead: show me {replies.words(self.pending.concept)} once more.{told}", Act.ASK_DEMO,
                Expects.DEMONSTRATION)

    def _resolve(self, ref: RefExpr, out: _Out, exclude: Sequence[str] = (), last: str | None = None) -> str | None:
        res = resolve(ref, scene_objects(self.scene), last_mentioned=last or self.last_mentioned,
                      mentioned=[x for x in (self.last_mover, self.last_landmark) if x], exclude=exclude)
        if isinstance(res, Resolved):
            return res.id
        if not isinstance(res, Missing) and self.state is State.IDLE and ref.text:
            self.asked_block = (self.text, ref.text)  # the answer ("the red one") is read in its place
        if isinstance(res, (Ambiguous, Missing)):
            out.say(res.question, Act.INFORM, self.expects)
        else:  # a set where one object is meant
            out.say(f"Which one of {ref.text} do you mean?", Act.INFORM, self.expects)
        return None

    def _request(self, req: Request, out: _Out) -> None:
        pred = req.predicate
        offered, self.offered_words = self.offered_words, None
        taught = {w for n in self.store.names() for w in n.split()}  # words learned are known words
        if any(w not in taught for w in pred.unknown_words):
            learnable = not pred.object_words and _new_words(pred.unknown_words, slips=True)
            if not (learnable and (offered == pred.unknown_words or _new_words(pred.unknown_words))):
                self.offered_words = pred.unknown_words if learnable else None
                out.say(replies.unknown_words(pred.unknown_words, learnable=learnable), Act.INFORM,
                        Expects.UTTERANCE)
                return
        if pred.goal is not None and pred.theme is None and pred.landmark is None:
            self._goal_request(pred, out)
            return
        if pred.theme is None:
            out.say("I can learn actions on one block and another, like 'move the red block around the green "
                    "block', and on a set of blocks, like 'build a row of blocks'.", Act.INFORM, Expects.UTTERANCE)
            return
        # The landmarks first when they are named outright: "move the block around the green block"
        # then asks only about the blocks that can be the theme.
        grounds: list[str | None] = [None] * len(pred.landmarks)
        for k, ref in enumerate(pred.landmarks):
            if ref.pronoun is None:
                grounds[k] = self._resolve(ref, out, exclude=[g for g in grounds if g])
                if grounds[k] is None:
                    return
        theme = self._resolve(pred.theme, out, exclude=[g for g in grounds if g])
        if theme is None:
            return
        binding = {"theme": theme}
        for k, ref in enumerate(pred.landmarks):
            if grounds[k] is None:
                grounds[k] = self._resolve(ref, out, exclude=[theme, *(g for g in grounds if g)], last=theme)
                if grounds[k] is None:
                    return
        binding.update(zip(lx.LANDMARK_ROLES, grounds))
        self.last_mentioned = binding.get("landmark", theme)
        verb = lx.VERB_BY_LEMMA.get(pred.verb)
        if verb is not None and verb.concept is None and verb.goal is None and pred.path is None \
                and pred.manner is None:  # "move the red block": a plain motion, nowhere in particular
            other = next((b.id for b in self.scene.objects if b.id != theme), theme)
            out.say(replies.where_to(pred.verb, names_for({"theme": theme, "landmark": other})), Act.INFORM,
                    Expects.UTTERANCE)
            return
        verb_word = pred.verb if verb is None or verb.concept is not None else None
        name = pred.concept_name
        manner = " ".join(m for m in (pred.manner, *pred.new_words) if m) or None  # new words read like manners
        self._perform_or_ask(_Pending(concept=name, roles=pred.roles, binding=binding, verb=verb_word,
                                      path=pred.path, manner=manner), out)

    def _goal_request(self, pred: Any, out: _Out) -> None:
        """A multi-object goal ('stack the blocks', 'build a row of the red and blue blocks'):
        the set's blocks are the binding; the concept, named by the goal, is learned with the
        dynamic binding and performed one block at a time."""
        goal = pred.goal
        members = goal.members if goal.members is not None else RefExpr(text="blocks", noun="block", plural=True)
        res = resolve(members, scene_objects(self.scene))
        if isinstance(res, (Ambiguous, Missing)):
            out.say(res.question, Act.INFORM, Expects.UTTERANCE)
            return
        ids = res.ids if isinstance(res, ResolvedSet) else (res.id,)
        count = goal.count or (res.count if isinstance(res, ResolvedSet) else None)
        if count is not None and count > len(ids):
            out.say(f"I see only {len(ids)} {'block' if len(ids) == 1 else 'blocks'} for that.", Act.INFORM,
                    Expects.UTTERANCE)
            return
        ids = tuple(ids[:count]) if count is not None else tuple(ids)
        if len(ids) < 2:
            out.say(f"I need at least two blocks to make a {replies.words(goal.shape)}; I see only "
                    f"{noun_phrase(ids[0]) if ids else 'none'}.", Act.INFORM, Expects.UTTERANCE)
            return
        name = pred.concept_name
        self._perform_or_ask(_Pending(concept=name, roles=(), binding=set_binding(ids), verb=pred.verb, path=None,
                                      manner=pred.manner, dynamic=True, shape=goal.shape), out)

    def _perform_or_ask(self, pending: _Pending, out: _Out) -> None:
        """The request is pending: a known concept is performed, an unknown one asks for a demonstration."""
        pending.concept = self._stored_name(pending.concept)
        self.pending = pending
        name = pending.concept
        concept = self.store.get(name)
        if concept is not None:
            missing = [r for r in concept.roles if r not in pending.binding and r not in DYNAMIC_ROLES]
            if missing and "theme" in pending.binding:
                # 'move the red block around': around which block? (not the planner's "role" words)
                theme = pending.binding["theme"]
                others = [o.id for o in scene_objects(self.scene) if o.id != theme]
                self.pending = None
                out.say(replies.which_other_block(name, noun_phrase(theme), noun_phrase(others[0]) if others else None),
                        Act.INFORM, Expects.UTTERANCE)
                return
            self._go(out, Event.KNOWN_CONCEPT)
            self._perform(out, concept)
            return
        if not self.may_teach:
            self.pending = None
            out.say(replies.not_allowed_to_teach(name), Act.INFORM, Expects.UTTERANCE)
            return
        self.pending.parent = self._parent_of(name)
        self._reset_demo()
        self._go(out, Event.UNKNOWN_CONCEPT)
        out.say(replies.ask_demo(name), Act.ASK_DEMO, Expects.DEMONSTRATION)

    def _stored_name(self, name: str) -> str:
        """The stored concept's name that has the same words as `name` ("zigzag the red block toward
        ..." and "move it in a zigzag toward ..." name one action: 'zigzag toward' and 'toward
        zigzag'), else `name` itself."""
        if not name or self.store.get(name) is not None:
            return name
        words = sorted(name.split())
        return next((n for n in self.store.names() if sorted(n.split()) == words), name)

    def _parent_of(self, name: str) -> str | None:
        """The stored concept this one refines: the longest name whose words are a proper subset."""
        words = set(name.split())
        cands = [n for n in self.store.names() if n != name and set(n.split()) < words]
        return max(cands, key=lambda n: len(n.split())) if cands else None

    # --- demonstrations ---------------------------------------------------------------------

    def _reset_demo(self) -> None:
        self.typist = None
        self.last_mover = None
        self.last_landmark = None
        self.last_move_relative = None

    def _await_demo(self, parsed: Any, out: _Out) -> None:
        if isinstance(parsed, Move) and not parsed.is_done:
            if self._typed_move(parsed, out):
                self._go(out, Event.DEMO_STARTED)
            else:
                self.typist = None
            return
        if isinstance(parsed, Move) and parsed.is_done:
            self._go(out, Event.DEMO_UNUSABLE)
            out.say(replies.nothing_moved(self._example_names()), Act.ASK_DEMO, Expects.DEMONSTRATION)
            return
        if isinstance(parsed, Answer) and parsed.kind == "yes":
            out.say(replies.how_to_type_moves(self._example_names()), Act.ASK_DEMO, Expects.DEMONSTRATION)
            return
        if (isinstance(parsed, Answer) and parsed.kind == "no" or isinstance(parsed, Unknown)) and self._put_right(out):
            return
        if self._restated(parsed, out):
            return
        if self._not_a_move(parsed, out):
            return
        out.say(f"I am waiting for a demonstration. {self._prompt_text()} (Say 'help' to hear how, or 'cancel' "
                "to stop.)", Act.ASK_DEMO, Expects.DEMONSTRATION)

    def _recording(self, parsed: Any, out: _Out) -> None:
        if isinstance(parsed, Command) and parsed.kind == "again":
            self._reset_demo()
            self._go(out, Event.AGAIN)
            out.say(replies.demo_restart(self.pending.concept if self.pending else "it"), Act.ASK_DEMO,
                    Expects.DEMONSTRATION)
            return
        if isinstance(parsed, Command) and parsed.kind == "done" or isinstance(parsed, Move) and parsed.is_done:
            if self.typist is not None and not self.typist.slides:  # only where it begins, or every move taken back
                out.say(replies.nothing_moved(self._example_names(), placed=bool(self.typist.placed)), Act.ASK_DEMO,
                        Expects.DEMONSTRATION)
                return
            theme = self.pending.binding.get("theme") if self.pending is not None and not self.pending.dynamic else None
            if self.typist is not None and theme is not None and all(sl.mover != theme for sl in self.typist.slides):
                # every move was of another block: nothing of the request's block to learn from
                moved = list(dict.fromkeys(noun_phrase(sl.mover) for sl in self.typist.slides))
                out.say(replies.theme_not_moved(noun_phrase(theme), moved), Act.ASK_DEMO, Expects.DEMONSTRATION)
                return
            try:
                demo = self._typed_demo()
            except DemoError as err:
                self._unusable(out, str(err))
                return
            self._start_verifying(out, demo)
            return
        if isinstance(parsed, Move):
            self._typed_move(parsed, out)
            return
        if self._not_a_move(parsed, out):
            return
        out.say("Tell me the next move, or say 'done' when you have finished.", Act.INFORM, Expects.DEMONSTRATION)

    def _scene_names(self) -> dict[str, str]:
        """The first two blocks of the scene as the roles of an example request."""
        return names_for(dict(zip(("theme", "landmark"), (b.id for b in self.scene.objects))))

    def _example_names(self) -> dict[str, str]:
        pending = self.pending
        return names_for(pending.binding if pending is not None else {})

    def _put_right(self, out: _Out) -> bool:
        """"No, I said around the green block" while the demonstration of a request is awaited (the
        request was misheard, or mistyped): the request as the person puts it right (nlu.correct)
        is taken instead, from the start; False when the correction fits nowhere in it."""
        from nlu.correct import correction_fragment, splice

        fragment = correction_fragment(self.text)
        if fragment is None or not self.request_text:
            return False
        fixed = splice(self.request_text, fragment, self.parse)
        again = self.parse(fixed, expects=Expects.UTTERANCE.value) if fixed is not None else None
        if not isinstance(again, Request) or fixed == self.request_text:
            return False
        self._reset()
        self._go(out, Event.CANCEL)
        self.text = self.request_text = fixed
        self._request(again, out)
        return True

    def _restated(self, parsed: Any, out: _Out) -> bool:
        """A whole request of another action before any move is shown ("move the red block around
        the green block", asked to show "off": it was misheard, or the person changed their mind):
        taken instead of the one awaiting its demonstration, from the start. A request with "it" or
        of the action being taught is no request but a move that cannot be typed (_not_a_move)."""
        pending = self.pending
        if not isinstance(parsed, Request) or pending is None or parsed.predicate.unknown_words \
                or self.further is not None:  # a second demonstration of a lesson under way: its answers stay
            return False
        pred = parsed.predicate
        if pred.theme is None or pred.theme.pronoun is not None or pred.concept_name == pending.concept:
            return False
        self._reset()
        self._go(out, Event.CANCEL)
        self.request_text = self.text
        self._request(parsed, out)
        return True

    def _not_a_move(self, parsed: Any, out: _Out) -> bool:
        """A request or an unreadable line while a demonstration is awaited: say why it is no
        move and what would be (True), or leave it to the caller (False)."""
        pending = self.pending
        if isinstance(parsed, Request) and parsed.predicate.unknown_words:
            from nlu.slips import looks_like

            first = parsed.predicate.unknown_words[0]  # 'begni with it to ...' reads as a new verb
            meant = looks_like(first, lx.SETUP_FORMS)
            if meant is not None and parsed.predicate.verb == first:
                out.say(replies.setup_slip(first, meant), Act.INFORM, Expects.DEMONSTRATION)
                return True
            out.say(replies.unknown_words_in_move(parsed.predicate.unknown_words, self._example_names()),
                    Act.INFORM, Expects.DEMONSTRATION)
            return True
        if isinstance(parsed, Request):
            path = parsed.predicate.path
            concept = pending.concept if pending is not None else None
            out.say(replies.move_not_readable_path(path, concept, self._example_names(), self.text), Act.INFORM,
                    Expects.DEMONSTRATION)
            return True
        if isinstance(parsed, Unknown) and parsed.unknown_words:
            out.say(replies.unknown_words_in_move(parsed.unknown_words, self._example_names()), Act.INFORM,
                    Expects.DEMONSTRATION)
            return True
        if isinstance(parsed, Unknown) and parsed.reason == "no action verb":
            out.say(replies.move_not_readable(None, self._example_names()), Act.INFORM, Expects.DEMONSTRATION)
            return True
        return False

    def _typed_move(self, move: Move, out: _Out) -> bool:
        """The moves of one typed line (move and move.more), each checked and added as a slide
        (agent.typed); all or none: False, with the reason said, when one cannot be made."""
        if self.typist is None:
            self.typist = Typist([Square(b.id, b.position[0], b.position[1], b.yaw, b.size) for b in self.scene.objects],
                                 self.scene.table.size, self.scene.block_size)
        typist = self.typist
        mark, before = typist.checkpoint(), (self.last_mover, self.last_landmark, self.last_mentioned)
        said: list[str] = []
        placed: list[str] = []
        for step in (move, *move.more):
            if step.setup and typist.slides:
                words = None
                out.say(replies.setup_too_late(len(typist.slides)), Act.INFORM, Expects.DEMONSTRATION)
            else:
                words = self._one_move(step, out)
            if words is None:
                typist.rollback(mark)
                self.last_mover, self.last_landmark, self.last_mentioned = before
                return False
            (placed if step.setup else said).append(words)
        if placed:
            self.n_placed += 1
            out.record = self._placed()
        out.say(replies.demo_step_ok(len(typist.slides), said, placed), Act.INFORM, Expects.DEMONSTRATION)
        return True

    def _one_move(self, move: Move, out: _Out) -> str | None:
        """Add one typed move; what it did in words, or None (with the reason said)."""
        pending = self.pending
        typist = self.typist
        names = self._example_names()
        if move.problem:
            out.say(replies.move_not_readable(move.problem, names), Act.INFORM, Expects.DEMONSTRATION)
            return None
        if move.slip is not None and move.slip[1] in lx.SETUP_FORMS and not move.setup:
            out.say(replies.setup_slip(*move.slip), Act.INFORM, Expects.DEMONSTRATION)  # 'frist put it ...': asked
            return None
        if move.slip is not None and move.landmark is None and not (move.relation is None and move.direction is not None):
            out.say(replies.unknown_words_in_move([move.slip[0]], names), Act.INFORM, Expects.DEMONSTRATION)
            return None  # 'now to its nroth': the word it cannot read, and the one it looks like
        theme = pending.binding.get("theme") if pending else None
        # 'it' on the first move is the block the request moves, not the last block named
        # (the request named the landmark last: "push the blue one toward the green one")
        if move.theme is not None:
            mover = self._resolve(move.theme, out, last=self.last_mover or theme)
        else:
            mover = self.last_mover or theme
        if mover is None:
            if move.theme is None:
                out.say("Which block do you move?", Act.INFORM, Expects.DEMONSTRATION)
            return None
        size = self.scene.block_size
        here = typist.positions[mover]
        landmark = None
        pair: list[str] = []  # 'now between the red block and the green block': both blocks
        if move.relation in lx.PAIR_PATHS:
            if len(move.landmarks) != 2:
                out.say(replies.move_not_readable(f"it does not say which two blocks it goes "
                                                  f"{replies.words(move.relation)}", names),
                        Act.INFORM, Expects.DEMONSTRATION)
                return None
            for ref in move.landmarks:
                ground = self._resolve(ref, out, exclude=[mover, *pair])
                if ground is None:
                    return None
                pair.append(ground)
            landmark = pair[0]
        elif move.landmark is not None:
            default = self.last_landmark or (pending.binding.get("landmark") if pending else None)
            landmark = self._resolve(move.landmark, out, exclude=[mover], last=default if default != mover else None)
            if landmark is None:
                return None
        relation = move.relation
        steps = move.distance
        if relation is not None and landmark is None:
            out.say(replies.move_not_readable(f"I don't know which block '{replies.words(relation)}' is about",
                                              names), Act.INFORM, Expects.DEMONSTRATION)
            return None
        if relation is not None:
            there = typist.positions[landmark]
            cardir = lx.RELATION_CARDIR.get(relation)
            if pair:  # halfway between the two
                target = np.mean([typist.positions[g] for g in pair], axis=0)
            elif cardir is not None:
                away = steps if steps is not None else STEP_BLOCKS
                target = there + np.array(_CARDIR_VEC[cardir]) * away * size
            elif relation in ("next_to", "against", "to"):
                target = beside(typist.squares[mover], here, typist.squares[landmark], there,
                                [typist.square_at(o) for o in typist.squares if o not in (mover, landmark)])
            elif relation == "near":
                target = _along(here, there, (steps or STEP_BLOCKS) * size)
            elif relation in ("toward", "away_from") and steps is not None:
                # '2 blocks closer to the blue block', '3 blocks farther from it': straight along the line
                gap = float(np.linalg.norm(here - there))
                if relation == "toward" and gap - steps * size < ADJACENT_BLOCKS * size:
                    out.say(replies.move_impossible(replies.too_close(noun_phrase(mover), noun_phrase(landmark),
                                                                      gap / size)), Act.INFORM, Expects.DEMONSTRATION)
                    return None
                target = _along(here, there, gap + (steps if relation == "away_from" else -steps) * size)
            else:
                out.say(replies.move_not_readable(replies.cannot_place(relation), names), Act.INFORM,
                        Expects.DEMONSTRATION)
                return None
        elif move.direction is not None:
            away = steps if steps is not None else STEP_BLOCKS
            target = here + np.array(_CARDIR_VEC[move.direction]) * away * size
        else:
            out.say(replies.move_not_readable("it does not say where the block goes", names), Act.INFORM,
                    Expects.DEMONSTRATION)
            return None
        around = None
        if move.via == "around" or move.turn is not None:
            if move.via_landmark is not None:
                around = self._resolve(move.via_landmark, out, exclude=[mover],
                                       last=landmark or (pending.binding.get("landmark") if pending else None))
                if around is None:
                    return None
            else:
                around = landmark or (pending.binding.get("landmark") if pending else None)
            if around is None or around == mover:
                out.say(replies.move_not_readable("it does not say which block it goes round", names),
                        Act.INFORM, Expects.DEMONSTRATION)
                return None
        turn = {"clockwise": -1, "counterclockwise": 1}.get(move.turn or "", 0)
        try:
            if move.setup:  # where the demonstration begins: put there, not recorded (agent.typed.Typist.place)
                typist.place(mover, (float(target[0]), float(target[1])))
            else:
                typist.add(Slide(mover, (float(target[0]), float(target[1])), around, turn))
        except TypedMoveError as err:
            out.say(replies.move_impossible(str(err)), Act.INFORM, Expects.DEMONSTRATION)
            return None
        self.last_mover = mover
        self.last_mentioned = mover
        self.last_move_relative = landmark is not None
        if landmark is not None:
            self.last_landmark = landmark
        blocks = steps if steps is not None else \
            (None if relation not in lx.RELATION_CARDIR and relation is not None else STEP_BLOCKS)
        ground = " and ".join(noun_phrase(g) for g in pair) if pair else noun_phrase(landmark) if landmark else None
        if move.setup:
            return replies.place_words(noun_phrase(mover), relation, ground, move.direction, blocks)
        return replies.move_words(noun_phrase(mover), relation, ground, move.direction, blocks,
                                  noun_phrase(around) if around else None, move.turn)

    def _typed_demo(self) -> Demonstration:
        """The typed moves as the tracker would have recorded them (agent.typed)."""
        if self.pending is None or self.typist is None or not self.typist.slides:
            raise DemoError("it has no moves")
        return self.typist.demonstration(self.pending.binding, source=f"typed:{self.sid}")

    def _demo_binding(self, demo: Demonstration) -> dict[str, str] | None:
        """The roles of the request on a recording: the request's objects when the recording has
        them, else the recording's own binding of the same roles."""
        want = self.pending.binding if self.pending else {}
        if self.pending is not None and self.pending.dynamic:
            # the dynamic binding is over whichever blocks the demonstration moves, so it may
            # show other blocks than the request's (or more of them); its own binding is kept
            if demo.n_objects < 2:
                return None
            return {r: o for r, o in demo.binding.items() if o in demo.objects}
        if want and all(o in demo.objects for o in want.values()):
            return dict(want)
        own = dict(demo.binding)
        if all(r in own and own[r] in demo.objects for r in want):
            return {r: own[r] for r in want}
        return None

    def _unusable(self, out: _Out, reason: str) -> None:
        self._reset_demo()
        self._go(out, Event.DEMO_UNUSABLE)
        out.say(replies.demo_unusable(reason), Act.ASK_DEMO, Expects.DEMONSTRATION)

    # --- verifying --------------------------------------------------------------------------

    def _start_verifying(self, out: _Out, demo: Demonstration) -> None:
        pending = self.pending
        parent = self.store.get(pending.parent) if pending.parent else None
        roles = tuple(r for r in pending.roles)
        demos, known, known_false = [demo], list(parent.confirmed if parent else ()), []
        earlier = self.store.get(self.more_of) if self.more_of else None
        if earlier is not None:
            # a further demonstration: what was confirmed stays, what was rejected stays out
            demos = [Demonstration.from_json(d) for d in earlier.demos] + [demo]
            known = list(dict.fromkeys(known + list(earlier.confirmed)))
            known_false = list(earlier.rejected)
        if self.further is not None:  # "here is another one" while questions were asked
            from agent.core.concepts import Pattern

            demos = [Demonstration.from_json(d) for d in self.further["demos"]] + [demo]
            known = list(dict.fromkeys(known + [Pattern.from_json(p) for p in self.further["known"]]))
            known_false = list(dict.fromkeys(known_false + [Pattern.from_json(p) for p in self.further["known_false"]]))
        try:
            lesson = start_lesson(demos, roles, dynamic=pending.dynamic, known=known, known_false=known_false)
        except DemoError as err:
            self._unusable(out, str(err))
            return
        self.lesson = lesson
        self.known_false = known_false
        if self.further is None:
            self.answers = []
        self.further = None
        self.last_demo = demo
        self.n_demos += 1
        out.record = Understood(pending.concept, demo, preprocess(demo, lesson.pp))
        self._go(out, Event.DEMO_DONE)
        self._next_question(out, Event.ANSWERED, first=True)

    def _question(self) -> tuple[str, dict[str, Any]]:
        """What to say for the current question, and its `question` object (docs/api.md)."""
        names = names_for(self.pending.binding)
        base = {"binding": dict(self.pending.binding)}
        if self.group:
            patterns = [m.pattern for m in self.group]
            spoken = spoken_parts(patterns, names)
            part_of = {k: n for n, (_, ks) in enumerate(spoken) for k in ks}
            parts = {"patterns": [p.to_json() for p in patterns], "parts": [text for text, _ in spoken],
                     "part_of": [part_of[k] for k in range(len(patterns))]}
            if self.which:
                return which_part(patterns, names), {**patterns[0].to_json(), **base, **parts, "kind": "which",
                                                     "confidence": round(float(self.group[0].q), 4)}
            return (group_question(patterns, names, self.pending.concept),
                    {**patterns[0].to_json(), **base, **parts, "kind": "group",
                     "confidence": round(float(min(m.q for m in self.group)), 4)})
        m = self.current
        return question(m.pattern, names), {**m.pattern.to_json(), **base, "kind": "pattern",
                                            "confidence": round(float(m.q), 4)}

    def _ask(self, out: _Out) -> None:
        text, q = self._question()
        out.say(text, Act.ASK_CONFIRM, self.expects, q)

    def _next_question(self, out: _Out, event: Event, first: bool = False) -> None:
        queue = self.lesson.queue
        self.group, self.which = self._spoken(queue.group()), False
        self.current = self.group[0] if self.group else queue.peek()
        if self.current is None:
            self._learn(out, Event.QUEUE_EMPTY)
            return
        if not first:
            self._go(out, event)
        self._ask(out)

    def _spoken(self, group: list[Mined]) -> list[Mined]:
        """A grouped question's patterns in the order its sentence says them (nlg.questions.spoken_parts:
        the two of a part said 'at the start and at the end' side by side), so that "Which part is
        wrong?" and the person's "the third" number the parts as they were heard."""
        if not group:
            return group
        spoken = spoken_parts([m.pattern for m in group], names_for(self.pending.binding))
        return [group[k] for _, ks in spoken for k in ks]

    def _named_wrong(self, wrong_parts: set[int] | None) -> tuple[set[int] | None, list[int]]:
        """The parts named wrong (indices into the spoken parts) as patterns: (the patterns
        wrong, the patterns to ask about one by one: those of a part that says two, 'stationary
        at the start and at the end', since either may be the wrong one)."""
        if wrong_parts is None:
            return None, []
        spoken = spoken_parts([m.pattern for m in self.group], names_for(self.pending.binding))
        wrong = {k for n in wrong_parts for k in spoken[n][1] if len(spoken[n][1]) == 1}
        unsure = [k for n in sorted(wrong_parts) for k in spoken[n][1] if len(spoken[n][1]) > 1]
        return wrong, unsure

    def _answer_group(self, out: _Out, verdict: bool | None, wrong: set[int] | None,
                      unsure: Sequence[int] = ()) -> None:
        patterns = [m.pattern for m in self.group]
        names = names_for(self.pending.binding)
        if verdict is False and wrong is not None and not wrong and not unsure:
            verdict = True  # "none of them is wrong"
        which = self.which  # "Which part is wrong?" was asked (not after "no, the distance changes")
        if verdict:
            self.lesson.queue.answer_group(patterns, True, asked_which=which)
        elif wrong is not None:
            bad = [patterns[k] for k in sorted(wrong)]
            ask = [patterns[k] for k in unsure]
            queue = self.lesson.queue
            queue.answer_group([p for p in patterns if p not in ask], False, wrong=bad, asked_which=which)
            if bad:
                out.say("I see: " + "; ".join(not_needed(p, names) for p in bad) + ".", Act.INFORM,
                        Expects.NONE)
            if ask:  # "stationary at the start and at the end" is wrong: at the start, at the end, or both?
                queue.followup = ask + [p for p in queue.followup if p not in ask]
                out.say(replies.ask_start_and_end(), Act.INFORM, Expects.NONE)
        else:
            self.lesson.queue.answer_group(patterns, verdict, asked_which=which)
            out.say("Then let me ask about each part.", Act.INFORM, Expects.NONE)
        self.answers.append({"patterns": [p.key for p in patterns],
                             "answer": "yes" if verdict else ("unknown" if verdict is None and wrong is None else "no"),
                             "wrong": [patterns[k].key for k in sorted(wrong or ())],
                             **({"ask_each": [patterns[k].key for k in unsure]} if unsure else {}),
                             "which": which})
        self._next_question(out, Event.ANSWERED)

    def _skip_group(self, out: _Out) -> None:
        patterns = [m.pattern for m in self.group]
        self.lesson.queue.answer_group(patterns, None, skip=True)
        self.lesson.queue.n_asked += self.which  # after a no: "which part is wrong?" was a question too
        out.say(replies.skipped(), Act.INFORM, Expects.NONE)
        self.answers.append({"patterns": [p.key for p in patterns], "answer": "skip", "wrong": [],
                             **({"after_no": True} if self.which else {})})
        self._next_question(out, Event.ANSWERED)

    def _verifying(self, parsed: Any, out: _Out) -> None:
        if isinstance(parsed, Command) and parsed.kind == "enough":
            n = len(self.lesson.queue.confirmed)
            self.lesson.queue.stop()
            out.say(replies.stop_asking(n), Act.INFORM, Expects.NONE)
            self._learn(out, Event.ENOUGH)
            return
        if isinstance(parsed, Command) and parsed.kind == "again":
            if parsed.arg == "do":  # "do it again", "try it": not before the questions are over
                out.say(replies.try_after_questions(self.pending.concept), Act.INFORM, Expects.NONE)
            self._ask(out)
            return
        if isinstance(parsed, Command) and parsed.kind == "another":
            self._another_now(out)
            return
        if self.group:
            names = names_for(self.pending.binding)
            texts = [text for text, _ in spoken_parts([m.pattern for m in self.group], names)]
            kind = parsed.kind if isinstance(parsed, Answer) else None
            if self.which:
                wrong, unsure = self._named_wrong(parse_parts(self.text, texts))
                if wrong is None and kind == "unknown" and skips(parsed):  # "skip": leave the whole question
                    self._skip_group(out)
                elif wrong is not None:
                    self._answer_group(out, False, wrong, unsure)
                elif kind == "yes":  # a yes names no part: ask for the number again
                    out.say(replies.which_number(len(texts)), Act.ASK_CONFIRM, self.expects, self._question()[1])
                else:  # "I don't know", or words the agent cannot place: it asks part by part
                    self._answer_group(out, False, None)
                return
            if kind == "yes":
                self._answer_group(out, True, None)
            elif kind == "no":
                # "no, the distance changes" names the wrong part; a plain "no" is asked about
                wrong, unsure = self._named_wrong(parse_parts(self.text, texts))
                if wrong or unsure:
                    self._answer_group(out, False, wrong, unsure)
                else:
                    self.which = True
                    self._ask(out)
            elif kind == "unknown" and skips(parsed):  # "skip": the whole question, not part by part
                self._skip_group(out)
            elif kind == "unknown":
                self._answer_group(out, None, None)
            else:
                out.say(replies.please_answer_yes_no(self._prompt_text()), Act.ASK_CONFIRM, Expects.YES_NO,
                        self._question()[1])
            return
        if isinstance(parsed, Answer) and parsed.kind in ("yes", "no", "unknown"):
            verdict = {"yes": True, "no": False, "unknown": None}[parsed.kind]
            self.lesson.queue.answer(self.current.pattern, verdict)
            self.answers.append({"pattern": self.current.pattern.key, "answer": parsed.kind,
                                 "correction": parsed.correction})
            if parsed.correction:
                out.say(replies.noted_correction(parsed.correction), Act.INFORM, Expects.NONE)
            self._next_question(out, Event.ANSWERED)
            return
        out.say(replies.please_answer_yes_no(self._prompt_text()), Act.ASK_CONFIRM, Expects.YES_NO,
                self._question()[1])

    def _learn(self, out: _Out, event: Event) -> None:
        """Store the concept (durably, before replying), then perform it."""
        pending = self.pending
        concept = finish(self.lesson, pending.concept, parent=pending.parent,
                         provenance={"session": self.sid, "answers": list(self.answers),
                                     "demo_sources": [d.source for d in self.lesson.demos]})
        try:
            self.store.put(concept)
            self.store.update_hierarchy(concept_implies)
        except Exception as err:  # the store is outside: report, do not crash the conversation
            _LOGGER.exception("session %s: storing %s failed", self.sid, concept.name)
            self._go(out, event)
            out.say(replies.store_failed(concept.name, str(err)), Act.ERROR, Expects.NONE)
            self._go(out, Event.PERFORM_DONE)
            out.acts[-1] = AgentAct(out.acts[-1].text, Act.ERROR, Expects.UTTERANCE)
            self._reset()
            return
        stored = self.store.get(concept.name) or concept
        self.lesson = None
        self.current = None
        self.group, self.which, self.more_of = [], False, None
        self._go(out, event)
        out.say(self._summary(stored), Act.INFORM, Expects.NONE)
        self._perform(out, stored)

    def _summary(self, concept: Concept) -> str:
        """'Now I know: to slide X around Y, Y stays put, and X ...' (the lesson in one sentence)."""
        pending = self.pending
        if pending.dynamic:
            return summary(f"make a {replies.words(pending.shape or pending.concept)}", concept.confirmed,
                           replies.EXPLAIN_NAMES)
        action = replies.action_phrase(pending.verb, "X", pending.path,
                                       replies.grounds(replies.EXPLAIN_NAMES, pending.binding), pending.manner)
        return summary(action, concept.confirmed, sweep=(concept.extent or {}).get("sweep"))

    # --- performing -------------------------------------------------------------------------

    def _action(self, pending: _Pending) -> str:
        if pending.dynamic:
            return replies.goal_phrase(pending.verb, pending.shape or pending.concept,
                                       [noun_phrase(o) for o in set_members(pending.binding)])
        names = names_for(pending.binding)
        return replies.action_phrase(pending.verb, names.get("theme"), pending.path,
                                     replies.grounds(names, pending.binding), pending.manner)

    def _perform(self, out: _Out, concept: Concept) -> None:
        """In state performing: perform_start, perform, perform_done; back to idle."""
        pending = self.pending
        action = self._action(pending)
        if self.performer is None:
            out.say(replies.cannot_perform_yet(concept.name), Act.INFORM, Expects.NONE)
            ok, message = False, ""
        else:
            out.say(replies.confirm_perform(action), Act.PERFORM_START, Expects.NONE)
            self._flush(out)
            scene = rearranged(self.scene, self.rng)
            result = None
            try:
                result = self.performer(concept, scene, dict(pending.binding))
                ok, message = bool(result.ok), str(getattr(result, "message", "") or "")
            except Exception as err:  # the performer is an outside thing (pybullet): report it
                _LOGGER.exception("session %s: performing %s failed", self.sid, concept.name)
                ok, message = False, replies.performing_broke()  # the details are in the log, not for the person
            self.scene = left_as(scene, result)
            self.last_result = result
            self.n_performed += 1
            out.record = Performed(concept.name, dict(pending.binding), result, ok, message)
            out.say(replies.performed(action, ok, message), Act.PERFORM_DONE, Expects.NONE)
        self.last_done = pending
        self._go(out, Event.PERFORM_DONE)
        out.acts[-1] = dataclasses.replace(out.acts[-1], expects=Expects.UTTERANCE)
        self.pending = None

    def _reset(self) -> None:
        self.pending = None
        self.lesson = None
        self.current = None
        self.group, self.which, self.more_of = [], False, None
        self.further, self.known_false = None, []
        self.answers = []
        self._reset_demo()

    # --- durability -------------------------------------------------------------------------

    def snapshot(self) -> dict[str, Any]:
        """The conversation as a JSON document (SESSION_SCHEMA): `restore` on another Session, in
        another process, continues it with the same pending question. The lesson is kept as its
        demonstrations and answers and rebuilt by mining them again."""
        lesson = self.lesson
        return {
            "schema": SESSION_SCHEMA, "sid": self.sid, "state": self.state.value, "turn": self.turn,
            "n_acts": self.n_acts, "pending": _pending_json(self.pending), "last_done": _pending_json(self.last_done),
            "lesson": None if lesson is None else {
                "demos": [d.to_json() for d in lesson.demos], "roles": list(lesson.roles), "dynamic": lesson.dynamic,
                "known": [p.to_json() for p in lesson.known], "known_false": self._known_false()},
            "current": None if self.current is None else self.current.pattern.key,
            "group": [m.pattern.key for m in self.group], "which": self.which, "more_of": self.more_of,
            "further": self.further,
            "answers": list(self.answers),
            "typed": None if self.typist is None else [sl.to_json() for sl in self.typist.slides],
            "typed_setup": None if self.typist is None else [sl.to_json() for sl in self.typist.placed],
            "last_mover": self.last_mover, "last_landmark": self.last_landmark, "last_mentioned": self.last_mentioned,
            "scene": self.scene.to_json(), "rng": self.rng.bit_generator.state, "may_teach": self.may_teach,
            "n_demos": self.n_demos, "n_performed": self.n_performed,
            "asked_block": None if self.asked_block is None else list(self.asked_block),
            "last_demo": self._doc("last_demo", self.last_demo, Demonstration.to_json),
            "last_performance": self._doc("last_performance", self.last_result, _performance_json),
        }

    def _doc(self, name: str, obj: Any, make: Callable[[Any], Any]) -> Any:
        made = self._docs.get(name)
        if made is None or made[0] is not obj:
            made = self._docs[name] = (obj, None if obj is None else make(obj))
        return made[1]

    def restore(self, doc: Mapping[str, Any]) -> None:
        """Continue the conversation of a `snapshot` document (ValueError when it is not one)."""
        from agent.core.concepts import Pattern
        from sim.scene import scene_from_json

        if doc.get("schema") != SESSION_SCHEMA:
            raise ValueError(f"session snapshot schema {doc.get('schema')!r}; this version reads {SESSION_SCHEMA}")
        self.state = State(doc["state"])
        self.turn, self.n_acts = int(doc["turn"]), int(doc["n_acts"])
        self.pending, self.last_done = _pending_of(doc["pending"]), _pending_of(doc["last_done"])
        self.answers = [dict(a) for a in doc["answers"]]
        self.scene = scene_from_json(doc["scene"])
        self.typist = None
        if doc["typed"] is not None:  # the typed moves again, on the table they started from (agent.typed)
            self.typist = Typist([Square(b.id, b.position[0], b.position[1], b.yaw, b.size) for b in self.scene.objects],
                                 self.scene.table.size, self.scene.block_size)
            for sl in doc.get("typed_setup") or ():  # where the demonstration begins (absent in older snapshots)
                placed = Slide.from_json(sl)
                self.typist.place(placed.mover, placed.target)
            for sl in doc["typed"]:
                self.typist.add(Slide.from_json(sl))
        self.last_mover, self.last_landmark = doc["last_mover"], doc["last_landmark"]
        self.last_mentioned = doc["last_mentioned"]
        self.rng.bit_generator.state = doc["rng"]
        self.may_teach = bool(doc.get("may_teach", True))
        self.n_demos, self.n_performed = int(doc.get("n_demos", 0)), int(doc.get("n_performed", 0))
        asked = doc.get("asked_block")  # "Which block do you mean?" open (absent in older snapshots)
        self.asked_block = None if asked is None else (str(asked[0]), str(asked[1]))
        self.last_demo = None if doc.get("last_demo") is None else Demonstration.from_json(doc["last_demo"])
        self.last_result = _performance_of(doc.get("last_performance"))
        self._docs = {"last_demo": (self.last_demo, doc.get("last_demo")),
                      "last_performance": (self.last_result, doc.get("last_performance"))}
        self.lesson, self.current, self.group, self.which = None, None, [], False
        self.more_of = doc.get("more_of")
        self.further = doc.get("further")
        self.known_false = []
        if doc["lesson"] is not None:
            ld = doc["lesson"]
            self.lesson = start_lesson([Demonstration.from_json(d) for d in ld["demos"]], tuple(ld["roles"]),
                                       dynamic=bool(ld["dynamic"]), known=[Pattern.from_json(p) for p in ld["known"]],
                                       known_false=[Pattern.from_json(p) for p in ld.get("known_false", ())])
            self.known_false = [Pattern.from_json(p) for p in ld.get("known_false", ())]
            queue = self.lesson.queue
            by_key = {m.pattern.key: m.pattern for m in self.lesson.mined}
            verdicts = {"yes": True, "no": False}
            for a in self.answers:  # the answers again, in order, as they were given
                if a.get("earlier"):  # given before a further demonstration: in the lesson's known patterns
                    continue
                if "patterns" in a:  # a grouped question (and, with `wrong`, which part was wrong)
                    parts = [by_key[k] for k in a["patterns"]]
                    wrong = [by_key[k] for k in a.get("wrong", ())]
                    ask = [by_key[k] for k in a.get("ask_each", ())]
                    named = a["answer"] == "no" and bool(wrong or ask)  # as _answer_group did
                    queue.answer_group([p for p in parts if p not in ask], verdicts.get(a["answer"]),
                                       wrong=wrong if named else None, skip=a["answer"] == "skip",
                                       asked_which=a.get("which"))
                    if ask:
                        queue.followup = ask + [p for p in queue.followup if p not in ask]
                    queue.n_asked += bool(a.get("after_no"))
                elif a["pattern"] in by_key:
                    queue.answer(by_key[a["pattern"]], verdicts.get(a["answer"]))
            self.group = self._spoken(queue.group())
            self.current = self.group[0] if self.group else queue.peek()
            self.which = bool(doc.get("which")) and bool(self.group)
            rebuilt = (None if self.current is None else self.current.pattern.key, [m.pattern.key for m in self.group])
            if doc["current"] is not None and rebuilt != (doc["current"], list(doc.get("group", ()))):
                raise ValueError(f"the lesson rebuilt from the snapshot asks {rebuilt!r}, not "
                                 f"{(doc['current'], doc.get('group'))!r}")

    def _known_false(self) -> list[dict[str, Any]]:
        """What the lesson under way was told is false before it began (the rejected patterns of the
        concept a further demonstration is for), as pattern documents."""
        return [p.to_json() for p in self.known_false]

    def prompt(self) -> AgentAct:
        """What the agent waits for now, as an act (said again when a conversation is resumed)."""
        if self.state is State.VERIFYING and self.current is not None and self.pending is not None:
            out = _Out()
            self._ask(out)
            return out.acts[-1]
        act = Act.ASK_DEMO if self.state in (State.AWAIT_DEMO, State.RECORDING) else Act.INFORM
        return AgentAct(self._prompt_text(), act, self.expects)


SESSION_SCHEMA = 1
"""Version of Session.snapshot documents."""


def _performance_json(result: Any) -> dict[str, Any]:
    """What a snapshot keeps of a performance (Recalled)."""
    execution = getattr(result, "execution", None)
    return {"ok": bool(getattr(result, "ok", False)), "message": str(getattr(result, "message", "") or ""),
            "execution": None if execution is None else execution.to_json()}


def _performance_of(doc: Mapping[str, Any] | None) -> Recalled | None:
    if doc is None:
        return None
    from sim.executor import Execution
    from sim.world import SimError

    execution = doc.get("execution")
    try:
        execution = None if execution is None else Execution.from_json(execution)
    except SimError as err:
        raise ValueError(f"the last performance in the snapshot: {err}") from None
    return Recalled(ok=bool(doc["ok"]), message=str(doc["message"]), execution=execution)


def _pending_json(p: _Pending | None) -> dict[str, Any] | None:
    if p is None:
        return None
    return {"concept": p.concept, "roles": list(p.roles), "binding": dict(p.binding), "verb": p.verb, "path": p.path,
            "manner": p.manner, "parent": p.parent, "dynamic": p.dynamic, "shape": p.shape}


def _pending_of(doc: Mapping[str, Any] | None) -> _Pending | None:
    if doc is None:
        return None
    return _Pending(concept=doc["concept"], roles=tuple(doc["roles"]), binding=dict(doc["binding"]), verb=doc["verb"],
                    path=doc["path"], manner=doc["manner"], parent=doc["parent"], dynamic=bool(doc["dynamic"]),
                    shape=doc["shape"])
