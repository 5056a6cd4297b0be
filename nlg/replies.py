"""The agent's replies other than questions: confirmations, failure reports, explanations, listings.

Pure functions from values to English text (questions about patterns live in nlg.questions).
Wording follows the paper's dialogue (section 4): "Can you show me what around means?",
"OK. Let me slide the red block around the green block."
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence

from agent.core.concepts import DYNAMIC_ROLES, Concept
from nlg.questions import statement
from nlu import lexicon as lx
from nlu.slips import looks_like

MOTION_VERB = "slide"
"""The verb of a confirmation when the request's verb only says 'move' (move, push, put...)."""

EXPLAIN_NAMES = {"theme": "X", "landmark": "Y", "landmark2": "Z", "set": "the blocks",
                 "last_moved": "the block moved last", "next_moved": "the next block moved"}
"""How an explanation names the roles of a concept: 'To slide X around Y: Y is always stationary...'."""


def words(name: str) -> str:
    """A concept or path id as words: 'away_from clockwise' -> 'away from clockwise'."""
    return name.replace("_", " ")


def _join(items: Sequence[str], word: str = "and") -> str:
    items = list(items)
    if not items:
        return ""
    if len(items) == 1:
        return items[0]
    return f"{', '.join(items[:-1])} {word} {items[-1]}"


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def ask_demo(concept: str) -> str:
    """Ask for a demonstration of an unknown action (the paper's 'Can you show me what around means?')."""
    return f"Can you show me what {words(concept)} means?"


def action_phrase(verb: str | None, theme: str | None, path: str | None, landmark: str | None,
                  manner: str | None = None) -> str:
    """'slide the red block around the green block clockwise' (verb None: the motion verb)."""
    parts = [verb or MOTION_VERB]
    if theme:
        parts.append(theme)
    if path:
        parts.append(words(path))
    if landmark:
        parts.append(landmark)
    if manner:
        parts.append(words(manner))
    return " ".join(parts)


def grounds(names: Mapping[str, str], roles: Iterable[str]) -> str | None:
    """What an action phrase relates the theme to: 'the green block', 'the red block and the
    green block' for a path of two grounds ('between'), None without a landmark role."""
    roles = set(roles)
    return " and ".join(names[r] for r in lx.LANDMARK_ROLES if r in roles and r in names) or None


def name_parts(name: str) -> tuple[str | None, str | None, str | None]:
    """A concept's name read back as the verb, path and manner of an action phrase: 'around
    clockwise' -> (None, 'around', 'clockwise'), 'lean against' -> ('lean', 'against', None),
    'wiggle next_to' -> ('wiggle', 'next_to', None) (a verb of its own, or a new word, first),
    'toward zigzag' -> (None, 'toward', 'zigzag') (new words after the path, like manners)."""
    def new(w: str) -> bool:  # a word of the name the lexicon does not know ('next_to' is 'next to')
        return not lx.is_known_word(w.replace("_", " ").split()[0])

    items = name.split()
    verb = None
    if items and ((v := lx.VERB_BY_LEMMA.get(items[0])) is not None and v.concept is not None or new(items[0])):
        verb = items.pop(0)
    manner = [w for w in items if w in lx.MANNER_IDS or new(w)]
    path = [w for w in items if w not in manner]
    return verb, " ".join(path) or None, " ".join(manner) or None


def set_phrase(names: Sequence[str]) -> str:
    """A set of blocks: ['the red block', 'the green block'] -> 'the red and green blocks'
    (noun phrases of another form are joined as they are)."""
    names = list(names)
    heads = [n[len("the "):-len(" block")] for n in names if n.startswith("the ") and n.endswith(" block")]
    if len(names) > 1 and len(heads) == len(names):
        return f"the {_join(heads)} blocks"
    return _join(names)


def goal_phrase(verb: str | None, shape: str, members: Sequence[str]) -> str:
    """A multi-object action: 'stack the red, green and blue blocks' (a verb that says the
    shape: stack, line up), else 'build the red, green and blue blocks into a row'."""
    entry = lx.VERB_BY_LEMMA.get(verb) if verb else None
    blocks = set_phrase(members)
    if entry is not None and entry.goal == shape:
        return f"{entry.forms[0]} {blocks}"
    return f"{verb or 'arrange'} {blocks} into a {words(shape)}"


def confirm_perform(action: str) -> str:
    """The perform_start confirmation: 'OK. Let me slide the red block around the green block.'"""
    return f"OK. Let me {action}."


def which_other_block(concept: str, theme: str, example: str | None) -> str:
    """A known action asked for without the block it is done relative to ('move the red block around')."""
    a = words(concept)
    ask = f"Which block should I move {theme} {a}?"
    return ask + (f" Say, for example, 'move {theme} {a} {example}'." if example else "")


def performed(action: str, ok: bool, message: str = "") -> str:
    """The perform_done report."""
    if ok:
        extra = "" if not message or message.lower().startswith("done") else f" {message}"
        return f"Done: I {past(action)}.{extra}"
    return f"I could not {action}." + (f" {message}" if message else "")


def performing_broke() -> str:
    """What is said when the performing machinery itself failed (the simulator or its process
    stopped): no exception names, and that nothing learned is lost."""
    return ("Something went wrong in my simulator while I was moving the blocks. "
            "What I have learned is kept: you can ask me again.")


def stopped_for_shutdown() -> str:
    """A performance cut short because the service is stopping (the PerformResult's message,
    after performed()'s 'I could not ...')."""
    return "I stopped before doing it: I am shutting down."


def past(action: str) -> str:
    """'slide the red block...' -> 'slid the red block...' (the verbs the agent performs)."""
    head, _, rest = action.partition(" ")
    irregular = {"slide": "slid", "put": "put", "set": "set", "spin": "spun", "lean": "leaned", "take": "took",
                 "bring": "brought", "build": "built", "make": "made"}
    if head in irregular:
        done = irregular[head]
    elif head.endswith("e"):
        done = head + "d"
    elif head.endswith("y") and head[-2:-1] not in VOWELS:
        done = head[:-1] + "ied"
    elif _doubles(head):
        done = head + head[-1] + "ed"
    else:
        done = head + "ed"
    return f"{done} {rest}".strip()


VOWELS = frozenset("aeiou")


def _doubles(verb: str) -> bool:
    """Whether a verb doubles its last consonant before -ed (a new word as well as a known one:
    'hop' -> 'hopped', 'zigzag' -> 'zigzagged', but 'wiggle' -> 'wiggled', 'heat' -> 'heated'): it
    ends consonant, single vowel, consonant (not w, x or y), and has one vowel group or ends in b, g or p."""
    if len(verb) < 3 or not verb.isalpha():
        return False
    a, b, c = verb[-3:]
    if a in VOWELS or b not in VOWELS or c in VOWELS or c in "wxy":
        return False
    groups = len(re.findall(r"[aeiou]+", verb))
    return groups == 1 or c in "bgp"


def cannot_perform_yet(concept: str) -> str:
    """The honest answer when no performer is wired into this service."""
    return f"I know what {words(concept)} means now, but I cannot perform actions yet."


def learned(concept: str, n_confirmed: int) -> str:
    """Said when a concept is stored."""
    return f"I have learned {words(concept)} ({n_confirmed} pattern{'s' if n_confirmed != 1 else ''} confirmed)."


def demo_unusable(reason: str) -> str:
    """The reply to a demonstration that cannot be used, with the reason."""
    reason = reason.rstrip(".")
    return f"I cannot use that demonstration: {reason}. Can you show me again?"


def next_move(n_moves: int) -> str:
    """What the agent waits for in the middle of typed moves (none yet: after where it begins)."""
    if not n_moves:
        return "Tell me the first move from there, and say 'done' when you have finished."
    return (f"Go on with the next move ({n_moves} move{'s' if n_moves != 1 else ''} so far), or say 'done' when "
            "you have finished.")


def demo_step_ok(n_moves: int, said: Sequence[str] = (), placed: Sequence[str] = ()) -> str:
    """Acknowledge the typed moves of one line, saying what each did (so a default distance
    is heard, never silent): 'OK, the red block slides 2 blocks west (1 move so far). ...'.
    `placed`: what the line put where the demonstration begins ('I put the red block to the
    north of the blue block, 2 blocks from it'), said first."""
    if placed and not said:
        return (f"OK, {_join(placed)}. That is where your demonstration begins: I watch only the moves "
                "from there. Now tell me the moves, and say 'done' when you have finished.")
    head = "OK, " + ", then ".join(said) if said else "OK"
    if placed:
        head = f"OK, {_join(placed)} to begin with (that is where your demonstration starts); then " + ", then ".join(said)
    return (f"{head} ({n_moves} move{'s' if n_moves != 1 else ''} so far). What next? "
            "Say 'done' when you have finished.")


def place_words(mover: str, relation: str | None, landmark: str | None, direction: str | None,
                blocks: float | None) -> str:
    """Where a setup put a block, in words: 'I put the red block to the north of the blue block,
    2 blocks from it', 'I put the red block 3 blocks west of where it was'."""
    return _to_where(f"I put {mover}", relation, landmark, direction, blocks, " of where it was")


def setup_slip(word: str, meant: str) -> str:
    """A typed move with a word that looks like a setup word ('frist put it north of ...')."""
    return (f"I don't know the word \"{word}\". Did you mean \"{meant}\"? If so, say it again with \"{meant}\": it "
            "says where the demonstration begins, and I put the block there without watching. Without it, the "
            "block slides there as one of the moves.")


def setup_too_late(n_moves: int) -> str:
    """A setup ('it starts to the north of ...') after the demonstration's first move."""
    moves = f"{n_moves} move{'s' if n_moves != 1 else ''}"
    return (f"Your demonstration has already begun ({moves} so far), so I can't change where it starts now. "
            "Say 'undo' to take moves back, or 'show it again' to start over and say where it begins first; "
            "or go on with the next move.")


def unplaced(block: str, before: bool) -> str:
    """'undo' with only setups typed: the last block put where the demonstration begins goes back
    (`before`: to where an earlier line put it, else to where it stood on the table)."""
    if before:
        return (f"OK, I took that back: {block} starts where you put it before. Tell me where it starts, or the "
                "first move.")
    return (f"OK, {block} is back where it stood, so your demonstration starts with it there. Tell me where it "
            "starts, or the first move.")


def move_words(mover: str, relation: str | None, landmark: str | None, direction: str | None,
               blocks: float | None, around: str | None = None, turn: str | None = None) -> str:
    """One typed move in words: 'the red block slides round the green block clockwise to the
    north of the green block', 'the red block slides 2 blocks west'."""
    text = f"{mover} slides"
    if around:
        text += f" round {around}"
        if turn:
            text += f" {words(turn)}"
    elif turn:
        text += f" {words(turn)}"
    return _to_where(text, relation, landmark, direction, blocks)


def _to_where(text: str, relation: str | None, landmark: str | None, direction: str | None,
              blocks: float | None, of_where: str = "") -> str:
    """`text` and where the block went: '2 blocks closer to the blue block', 'to the north of the
    blue block, 2 blocks from it', '3 blocks west' (and `of_where`, ' of where it was')."""
    if relation in ("toward", "away_from") and blocks is not None:
        return f"{text} {_blocks(blocks)} {'closer to' if relation == 'toward' else 'farther from'} {landmark}"
    if relation is not None:
        where = lx.RELATION_WORDS.get(relation, words(relation))
        if relation in lx.RELATION_CARDIR and blocks is not None:
            return f"{text} {where} {landmark}, {_blocks(blocks)} from it"
        return f"{text} {where} {landmark}"
    if direction is not None:
        return f"{text} {_blocks(blocks or 0)} {lx.DIRECTION_WORDS[direction]}{of_where}"
    return text


def _blocks(n: float) -> str:
    n = int(n) if float(n).is_integer() else n
    return f"{n} block{'s' if n != 1 else ''}"


def how_to_type_moves(names: Mapping[str, str]) -> str:
    """The answer to 'yes' when asked for a demonstration: how to type one."""
    theme, landmark = names.get("theme", "the block"), names.get("landmark", "the other block")
    return (f"Go ahead: tell me each move, like 'move {theme} to the north of {landmark}' or 'now 2 blocks "
            f"to the left', then say 'done'. To begin somewhere else, say so first: 'it starts next to {landmark}'.")


def _move_examples(names: Mapping[str, str]) -> str:
    theme, landmark = names.get("theme", "the block"), names.get("landmark", "the other block")
    if landmark == ROLE_OTHER:
        return f"'move {theme} 2 blocks to the left'"
    return f"'move {theme} to the north of {landmark}' or 'now 2 blocks to the left'"


ROLE_OTHER = "the other block"


def move_not_readable(problem: str | None, names: Mapping[str, str]) -> str:
    """A typed move the agent cannot read: why, and what a move looks like (never a guess)."""
    why = f": {problem.rstrip('.')}" if problem else ""
    return f"I can't make that move{why}. Tell me where the block goes, for example {_move_examples(names)}."


def _path_as_said(path: str, text: str | None) -> str:
    """The words the person used for `path` ('closer to' for toward), else its usual word."""
    said = (text or "").lower()
    phrases = next((e.phrases for e in lx.PATHS if e.id == path), ())
    found = [ph for ph in phrases if re.search(rf"\b{re.escape(ph)}\b", said)]
    return max(found, key=len) if found else lx.RELATION_WORDS.get(path, words(path))


def move_not_readable_path(path: str | None, concept: str | None, names: Mapping[str, str],
                           text: str | None = None) -> str:
    """A request ('move it around the green block') where a typed move was expected (`text`: as typed)."""
    examples = _move_examples(names)
    landmark = names.get("landmark", ROLE_OTHER)
    if path in ("toward", "away_from") and landmark != ROLE_OTHER:  # with a count it is a place
        theme = names.get("theme", "the block")
        examples = (f"'move {theme} to the north of {landmark}', 'now 2 blocks to the left' or 'now 2 blocks "
                    f"{'closer to' if path == 'toward' else 'farther from'} {landmark}'")
    if path is not None and concept is not None and path in concept.split():
        return (f"That is what I am asking you to show me: I don't know yet what {words(concept)} means. "
                f"Show me one move at a time, saying where the block goes, for example {examples}; "
                "then say 'done'.")
    if path is not None:
        return (f"I can't follow \"{_path_as_said(path, text)}\" in a typed move: it says how the "
                f"block moves, not where it ends up. Tell me the place it goes to, for example {examples}.")
    return move_not_readable(None, names)


def _quoted(found: Sequence[str]) -> str:
    """Unknown words quoted, each once ("blah blah"), a very long one cut short (2000 x's)."""
    return _join([f'"{w if len(w) <= 24 else w[:20] + "..."}"' for w in dict.fromkeys(found)])


def unknown_words_in_move(found: Sequence[str], names: Mapping[str, str]) -> str:
    found = list(dict.fromkeys(found))
    quoted = _quoted(found)
    slips = {w: m for w in found if (m := looks_like(w))}  # a suggestion only when every word has one
    meant = f" Did you mean {_quoted([slips[w] for w in found])}?" if len(slips) == len(found) else ""
    return (f"I don't know the word{'s' if len(found) > 1 else ''} {quoted}, so I can't make that move.{meant} "
            f"Tell me where the block goes, for example {_move_examples(names)}.")


def cannot_place(relation: str) -> str:
    """Why a typed move cannot put a block in this relation."""
    if relation in ("on", "over"):
        return ("typed moves slide blocks on the table, so I can't put one on top of another; show me with "
                "a recording instead (say 'help')")
    if relation == "between":
        return "I can't tell how far between; say one side, like 'to the north of the green block'"
    return f"I can't tell where '{words(relation)}' puts it; say a side, like 'to the north of the green block'"


def too_close(mover: str, landmark: str, gap: float) -> str:
    """Why '4 blocks closer to the blue block' cannot be made from 3 blocks away."""
    n = round(gap * 2) / 2
    return (f"{mover} is only {_blocks(n)} from {landmark} (centre to centre), so it would run into it; say fewer "
            f"blocks, or 'next to {landmark}'")


def move_impossible(reason: str) -> str:
    return f"I can't make that move: {reason.rstrip('.')}."


def theme_not_moved(theme: str, moved: Sequence[str]) -> str:
    """'done' after typed moves that never moved the block the request is about."""
    return (f"In what you showed me, {theme} did not move: only {_join(list(moved))} did. Show me how {theme} "
            f"moves, like 'move {theme} to the east of it', then say 'done'; or say 'show it again' to start over.")


def nothing_moved(names: Mapping[str, str], placed: bool = False) -> str:
    """'done' before any move of a typed demonstration: nothing to use yet, and how to move.
    `placed`: blocks were put where it begins, but nothing moved from there."""
    theme, landmark = names.get("theme", "the block"), names.get("landmark", "the other block")
    if placed:
        return ("You have said where the demonstration begins, but not moved anything from there yet. Tell me "
                f"each move, like 'now to the east of {landmark}' or 'now 2 blocks to the left', then say 'done'.")
    return (f"You have not moved anything yet. Tell me each move, like 'move {theme} to the east of {landmark}' "
            "or 'now 2 blocks to the left', then say 'done'.")


def undone(n_moves: int, theme: str | None) -> str:
    """'undo' in a typed demonstration: the last move taken back, and where that leaves it."""
    where = f"{theme} is back where it was" if theme else "the block is back where it was"
    if not n_moves:
        return f"OK, I took back that move: {where}, and nothing is moved yet. Tell me the first move."
    return (f"OK, I took back that move: {where} ({n_moves} move{'s' if n_moves != 1 else ''} so far). "
            "What next? Say 'done' when you have finished.")


def nothing_to_undo(typing: bool) -> str:
    """'undo' with no typed move to take back."""
    if typing:
        return "There is no move to take back yet. Tell me the first move, or say 'cancel' to stop."
    return "There is nothing to take back: 'undo' takes back the last move you typed while showing me something."


def thanks() -> str:
    return "You're welcome."


def praised(did_something: bool) -> str:
    """'well done', 'good job': praise for what the agent did (or, before it did anything, kind words)."""
    return "Thank you!" if did_something else "Thank you! I haven't done anything yet, though."


def nothing_to_finish(kind: str, names: Mapping[str, str]) -> str:
    """'done' or 'that's enough' when nothing is under way: that there is nothing to end, and
    what the person can do."""
    theme, landmark = names.get("theme", "the red block"), names.get("landmark", "the green block")
    what = ("Nothing is being shown to me right now, so there is nothing to finish"
            if kind == "done" else "I am not asking you anything right now")
    return (f"{what}. Ask me to do something, like 'move {theme} around {landmark}': if I don't know it yet, I'll "
            "ask you to show me, and you say 'done' when you have shown me. Say 'help' for more.")


def goodbye(idle: bool = True) -> str:
    """'bye': the conversation can end; what was learned stays."""
    if idle:
        return "Goodbye! I'll remember what you taught me."
    return "Goodbye! We are in the middle of something: say 'cancel' to stop it, or we can go on."


def move_outside_lesson(names: Mapping[str, str]) -> str:
    """A single typed move ('move the red block to the east of the green block') when no
    demonstration is under way: why it is not done, and what to do instead."""
    theme, landmark = names.get("theme", "the block"), names.get("landmark", "the other block")
    return (f"I don't move a block to a place on its own: I do the actions you teach me. Ask me for one, like "
            f"'move {theme} around {landmark}'; if I don't know it yet, I'll ask you to show me, and then you "
            "can type moves like that one.")


def ask_start_and_end() -> str:
    """A part said 'at the start and at the end' is wrong: either may be; each is asked on its own."""
    return "Then let me ask about the start and the end on their own."


def which_number(n_parts: int) -> str:
    """A 'yes' to "Which part is wrong?": it names no part; ask for the number again."""
    return (f"Which one is wrong? Say its number, 1 to {n_parts}, for example 'the second', or 'none' if they "
            "are all right.")


def demo_restart(concept: str) -> str:
    """'Show it again' during a demonstration: start over."""
    return f"Let's start over. Show me what {words(concept)} means, one move at a time."


def explain(concept: Concept, names: Mapping[str, str] | None = None) -> str:
    """'What does around mean?': the confirmed patterns of a concept in plain English."""
    names = {**EXPLAIN_NAMES, **(names or {})}
    if any(r in DYNAMIC_ROLES for r in concept.roles):  # a multi-object goal, named by its shape
        head_action = f"make a {words(concept.name)}"
    else:
        verb, path, manner = name_parts(concept.name)
        head_action = action_phrase(verb, names.get("theme") if "theme" in concept.roles else None,
                                    path, grounds(names, concept.roles), manner)
    if not concept.confirmed:
        return f"I know the word {words(concept.name)}, but nobody confirmed anything about it yet."
    facts = [statement(p, names) for p in concept.confirmed]
    text = f"To {head_action}: {'; '.join(facts)}."
    if concept.parent:
        text += f" It is a kind of {words(concept.parent)}."
    return _cap(text)


def not_known(concept: str) -> str:
    """The reply to explain/forget of a concept that is not in the store."""
    return f"I don't know what {words(concept)} means."


def learning_now(concept: str, state: str, told: Sequence, names: Mapping[str, str]) -> str:
    """'What does around mean?' while around is being taught: what the agent has learned so far
    (`told`: the patterns confirmed until now)."""
    if state in ("await_demo", "recording"):
        return (f"That is what I am learning right now: show me what {words(concept)} means and I'll ask you a few "
                "questions about it.")
    if not told:
        return (f"That is what I am learning right now: you showed me, and I am asking what matters in it. "
                "Nothing is settled yet.")
    said = _join([statement(p, names) for p in told])
    return f"That is what I am learning right now. So far you have told me that {said}."


def where_to(verb: str, names: Mapping[str, str]) -> str:
    """'move the red block' with no word for how or where: what to add (`names`: the block
    asked about as theme, another block of the scene as landmark)."""
    theme, other = names.get("theme", "the red block"), names.get("landmark", "the green block")
    return (f"How should I {verb} {theme}? Say how it goes with another block, like '{verb} {theme} around {other}', "
            f"'{verb} {theme} toward {other}' or '{verb} {theme} next to {other}'.")


def skipped() -> str:
    """'skip' to a grouped question: all of it is left open."""
    return "OK, let's leave those."


def try_after_questions(concept: str) -> str:
    """'Do it again' or 'try it' while the agent is still asking about the demonstration."""
    return (f"I'll try {words(concept)} myself as soon as I have asked my questions. Say 'that's enough' if you "
            "want me to try it now.")


def forgotten(concept: str) -> str:
    return f"OK. I have forgotten what {words(concept)} means."


def know(names: Sequence[str], parents: Mapping[str, str | None] | None = None, learning: str | None = None) -> str:
    """'What do you know?': the learned concepts, their hierarchy in brackets (`learning`: the
    concept being taught right now, not stored yet)."""
    now = f" I am learning what {words(learning)} means right now." if learning else ""
    if not names:
        if learning:
            return f"I don't know any actions yet.{now}"
        return ("I don't know any actions yet, but I learn them by watching you: ask me to do something with the "
                "blocks, and show me how.")
    if learning:
        return f"I know {_join([words(n) for n in names])}.{now}"
    parents = parents or {}
    items = []
    for name in names:
        parent = parents.get(name)
        items.append(f"{words(name)} (a kind of {words(parent)})" if parent else words(name))
    return f"I know {_join(items)}. {LEARN_MORE}"


LEARN_MORE = "I can learn more: ask me to do something I don't know, and show me how."
"""What 'what can you do?' adds to the list: that new actions are learned by being shown."""


def unknown_words(found: Sequence[str], learnable: bool = False) -> str:
    """A clear question about words the lexicon does not have (each named once), with the
    known words they look like a typing slip of ('teh' -> 'the', 'aroudn' -> 'around'); with
    `learnable`, that saying the same again teaches them as new words ("bounce", not "once")."""
    found = list(dict.fromkeys(found))
    quoted = _quoted(found)
    slips = {w: m for w in found if (m := looks_like(w))}  # a suggestion only when every word has one
    meant = (f" Did you mean {_quoted([slips[w] for w in found if w in slips])}?" if len(slips) == len(found)
             else "")
    if learnable:
        it = "them" if len(found) > 1 else "it"
        return (f"I don't know the word{'s' if len(found) > 1 else ''} {quoted}.{meant} If you meant {quoted}, "
                f"say the same again and you can show me what {it} means.")
    return (f"I don't know the word{'s' if len(found) > 1 else ''} {quoted}.{meant} "
            f"Can you say it another way, for example 'move the red block around the green block'?")


def not_understood() -> str:
    return ("Sorry, I did not understand that. You can ask me to move a block, for example "
            "'move the red block around the green block', ask 'what do you know?', or say 'help'.")


def no_question_open() -> str:
    """A yes or no when nothing was asked (after a lesson, say)."""
    return ("I have not asked you anything just now. You can ask me to move a block, for example "
            "'move the red block around the green block', or say 'help'.")


def cancelled() -> str:
    return "OK, never mind."


def timed_out() -> str:
    return "I stopped waiting. Ask me again when you are ready."


def nothing_to_repeat() -> str:
    return "There is nothing to show again yet. Ask me to do something first."


def not_now(state: str, expected: str) -> str:
    """A polite refusal of an input the current state does not take (an InvalidTransition)."""
    return f"I can't do that right now: {expected}"


def stop_asking(n_confirmed: int) -> str:
    """'That's enough questions'."""
    if n_confirmed == 0:  # not "the 0 things you confirmed"
        return "OK, no more questions. You have not confirmed anything yet, so I will go by what you showed me."
    if n_confirmed == 1:
        return "OK, no more questions. I will go by the one thing you confirmed."
    return f"OK, no more questions. I will go by the {n_confirmed} things you confirmed."


def noted_correction(correction: str) -> str:
    return f"I see, \"{correction}\". I will keep that in mind."


def please_answer_yes_no(question_text: str) -> str:
    return f"Please answer yes or no (or 'I don't know'). {question_text}"


def store_failed(concept: str, reason: str) -> str:
    return f"I could not save what {words(concept)} means: {reason}"


# --- the service's limits and roles (agent/node.py, the secure profile) ---------------------

def not_allowed_to_teach(concept: str) -> str:
    """A request for an unknown action from someone who may not teach new ones."""
    return f"I don't know how to {words(concept)} yet, and only a teacher can show me new actions."


def not_allowed_to_forget() -> str:
    """'Forget X' from someone who may not change what the agent knows."""
    return "Sorry, only a teacher can make me forget what I have learned."


def too_long(limit: int) -> str:
    """An utterance past the service's length limit."""
    return f"That was too long for me. Please say it in fewer words (at most {limit} characters)."


def demo_too_big(what: str) -> str:
    """A demonstration past one of the service's limits ('it has 20000 frames; at most 5000')."""
    return demo_unusable(what)


def busy() -> str:
    """Inputs arrive faster than the agent can take them."""
    return "Sorry, I cannot keep up. Please wait for my answer before saying more."


# --- orientation: greetings, help, what the agent did ------------------------------------------

def greeting(idle: bool = True) -> str:
    """The answer to 'hello'."""
    if not idle:
        return "Hello!"
    return ("Hello! I learn new ways to move blocks by watching you. Ask me to do something, like 'move the red "
            "block around the green block'; if I don't know how yet, I'll ask you to show me. Say 'help' to hear "
            "how, or 'what blocks are there?' to hear what I see.")


def _three_ways(names: Mapping[str, str]) -> str:
    theme, landmark = names.get("theme", "the red block"), names.get("landmark", "the green block")
    if theme == ROLE_THEME:
        theme = "the red block"
    if landmark == ROLE_OTHER:
        landmark = "the green block"
    return ("You can show me in three ways. 1) Type the moves one at a time: for example "
            f"'move {theme} to the east of {landmark}', then 'now to its north', then 'now 2 blocks to the left', "
            "and say 'done' at the end; I slide the block the way a hand would. To say where the demonstration "
            f"begins, say it first, like 'first put {theme} to the south of {landmark}' or 'it starts next to "
            f"{landmark}': I put it there and watch only the moves after that. 2) Send a recording of a "
            "demonstration: in showme chat, '/demo FILE' with a trajectory file (frame,object,x,y). "
            "3) Record yourself moving a block: in showme chat, '/record', drag the block in the simulator "
            "window (showme sim --gui), then '/stop'.")


ROLE_THEME = "the moving block"


def help_text(state: str, names: Mapping[str, str], concept: str | None = None, asking: str = "pattern") -> str:
    """'help', '/help', 'how do I show you?': what the person can do now, with examples
    (`asking`, while verifying: the question's kind, 'pattern', 'group' or 'which')."""
    if state in ("await_demo", "recording"):
        return f"{_three_ways(names)} Say 'cancel' to stop."
    if state == "verifying":
        how = {"group": "When I say several things at once, answer yes if all of them are right, or no, and I "
                        "will ask which part is wrong (you can also say it straight away, like 'no, the distance "
                        "changes').",
               "which": "Now tell me which parts are wrong, by their numbers ('2', '1 and 3', 'the last one') or in "
                        "your words; 'none' if they are all right after all, 'I don't know' to go through them one "
                        "at a time."}.get(asking, "Answer yes or no (or 'I don't know'), as you meant it.")
        return ("I am asking about the demonstration you gave me, to learn what matters in it. "
                f"{how} Say 'what do you mean?' to hear the question another way, and 'that's enough' when you "
                "want me to stop asking and try it myself.")
    return ("Ask me to move a block, like 'move the red block around the green block' or 'push the blue block "
            "toward the green one'. If I don't know how yet, I'll ask you to show me, then ask a few yes or no "
            f"questions and try it myself in a new arrangement of the blocks. {_three_ways(names)} You can also "
            "ask 'what blocks are there?', 'where is the red block?', 'what do you know?', 'what does around "
            "mean?' or 'what did you do?', and say 'cancel' at any time.")


def _part(statement_: str, gloss_: str | None) -> str:
    return f"{statement_} (that is, {gloss_})" if gloss_ else statement_


def clarify(kind: str, concept: str, action: str, parts: Sequence[tuple[str, str | None]]) -> str:
    """'what do you mean?' while the agent asks about a demonstration: what the question asks,
    each of its parts in plain words (`parts`: (statement, another way to say it or None)), and
    how to answer. `kind` is the question's: 'pattern' (one thing), 'group' (several at once)
    or 'which' (which of them is wrong)."""
    concept = words(concept)
    if kind == "pattern" or len(parts) == 1:
        text, other = parts[0]
        return (f"I mean: whenever I {action}, should it be so that {text}?" + (f" That is, {other}." if other else "")
                + f" I saw it in what you showed me, but I don't know yet whether it matters for {concept} or just "
                "happened that time. Say yes or no, or 'I don't know' if you can't tell.")
    listed = "; ".join(f"{k}) {_part(t, g)}" for k, (t, g) in enumerate(parts, start=1))
    if kind == "which":
        return (f"You said that not all of what I said about {concept} is right. These are the parts: {listed}. "
                "Tell me which are wrong by their numbers, like '2' or '1 and 3', or in your own words, like 'it "
                "does not stay put'. Say 'I don't know' and I will ask about each part on its own.")
    return (f"I think {concept} means {len(parts)} things together: {listed}. I saw each of them in what you "
            f"showed me, but I don't know yet whether they matter or just happened that time. Say yes if every "
            f"one of them should be so whenever I {action}. If any is wrong, say no and I will ask you which. Say "
            "'I don't know' and I will ask about each part on its own.")


def clarify_nothing(state: str, action: str | None = None) -> str:
    """'what do you mean?' when no question is under way."""
    if state in ("await_demo", "recording"):
        how = f"how to {action}" if action else "this action"
        return (f"I mean: I don't know {how} yet, so I'd like you to show me once; then I'll ask a few questions "
                "and try it myself. Say 'help' to hear the three ways to show me.")
    return "I haven't asked you anything. Ask me to move a block, like 'move the red block around the green block'."


def intro() -> str:
    """What `showme chat` prints on start: what the person can do, in one short paragraph."""
    return ("Talk to me in plain English. Ask me to move a block, like 'move the red block around the green "
            "block'. If I don't know how, show me: type the moves one at a time ('move the red block to the east "
            "of the green block', 'now to its north', ... 'done'; 'it starts next to the green block' first says "
            "where it begins), send a recording with /demo FILE, or /record "
            "a drag in the simulator window and /stop. I'll ask a few yes or no questions and then do it myself. "
            "Say 'help' at any time, or 'quit' to leave.")


def nothing_done_yet(state: str = "idle", concept: str | None = None) -> str:
    """'what did you do?' before any performance (`concept`: the one being taught, in `state`)."""
    if concept and state in ("await_demo", "recording"):
        return f"I haven't done anything yet: you are showing me what {words(concept)} means, and I am watching."
    if concept and state == "verifying":
        return (f"I haven't done anything yet: I am asking about what you showed me, and then I'll try "
                f"{words(concept)} myself.")
    return "I haven't done anything yet. Ask me to move a block, like 'move the red block around the green block'."


def recap(action: str, ok: bool, message: str, motion: str | None, concept: str = "it",
          acted: bool = True) -> str:
    """'what did you do?': the last performance in words, and how the check went (`acted`
    False: nothing was moved, the message says why)."""
    if not acted:
        why = message.rstrip(".") or "I found no way to do it"
        return (f"I tried to {action}, but {why[0].lower()}{why[1:]}. Say 'do it again' to let me try in another "
                f"arrangement of the blocks, or 'forget {words(concept)}' and show me again.")
    first = message.rstrip(".") + ". " if message.startswith("First ") else ""  # the setup, in the order done
    text = f"{first}{'Then ' if first else ''}I {past(action)}"
    if motion:
        text += f": {motion}"
    text += "."
    if message and not first and not message.lower().startswith("done"):
        text += f" {message.rstrip('.')}."
    if ok:
        return text + " I checked it against what you showed me, and it matches."
    if not message:
        text += " It did not match what you showed me."
    return text + (f" Say 'do it again' to let me try in another arrangement of the blocks, or 'forget "
                   f"{words(concept)}' and show me again.")
