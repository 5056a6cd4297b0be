"""The closed vocabularies of showme as data: verbs, paths, manners, colours, nouns, goals, commands.

Everything the parser (nlu/parse.py), the answer reader (nlu/answers.py) and the speech
grammars know about English lives here, one explicit table per word class. Each entry has
one canonical id (the string used in predicates, concept names and JSON) and its surface
phrases. `all_words()` is the whole vocabulary, for building Vosk grammars.

Conventions: the user stands at the south edge of the table looking north, so "left" is
west (-x), "right" east (+x), "behind"/"back"/"away" north (+y), "in front" south (-y).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from nlu.answers import ANSWER_PHRASES


class LexiconError(ValueError):
    """A lexicon table that is not well formed (a duplicate id or phrase)."""


@dataclass(frozen=True, slots=True)
class Verb:
    """An action verb and its inflections."""

    lemma: str
    """Canonical form, e.g. 'slide'; the `pred` of a VoxML predicate."""
    forms: tuple[str, ...]
    """Every surface form, the lemma included, e.g. ('slide', 'slides', 'slid', 'sliding')."""
    concept: str | None = None
    """The word it adds to a concept name, for verbs whose meaning is more than motion
    ('lean' in 'lean against'); None for motion verbs (move, slide, push...), which do not
    change the concept."""
    goal: str | None = None
    """The multi-object shape the verb builds when its object is a set and it has no
    landmark: 'stack the blocks' -> 'stack', 'line up the blocks' -> 'row'."""


@dataclass(frozen=True, slots=True)
class Entry:
    """A canonical id with its surface phrases (one or more words each)."""

    id: str
    """Canonical id, e.g. 'away_from', 'counterclockwise', 'grey'."""
    phrases: tuple[str, ...]
    """Lower-case phrases, e.g. ('away from', 'farther from')."""


def _regular(lemma: str, *extra: str) -> tuple[str, ...]:
    """The lemma, its -s form and any irregular or spelled-out forms given in `extra`."""
    third = lemma + ("es" if re.search(r"(s|sh|ch|x|z)$", lemma) else "s")
    return (lemma, third, *extra)


VERBS: tuple[Verb, ...] = (
    Verb("move", _regular("move", "moved", "moving")),
    Verb("slide", _regular("slide", "slid", "sliding")),
    Verb("push", _regular("push", "pushed", "pushing")),
    Verb("pull", _regular("pull", "pulled", "pulling")),
    Verb("put", _regular("put", "putting")),
    Verb("place", _regular("place", "placed", "placing")),
    Verb("set", _regular("set", "setting")),
    Verb("carry", ("carry", "carries", "carried", "carrying")),
    Verb("drag", _regular("drag", "dragged", "dragging")),
    Verb("shove", _regular("shove", "shoved", "shoving")),
    Verb("shift", _regular("shift", "shifted", "shifting")),
    Verb("nudge", _regular("nudge", "nudged", "nudging")),
    Verb("bring", _regular("bring", "brought", "bringing")),
    Verb("take", _regular("take", "took", "taken", "taking")),
    Verb("lean", _regular("lean", "leaned", "leant", "leaning"), concept="lean"),
    Verb("rotate", _regular("rotate", "rotated", "rotating"), concept="rotate"),
    Verb("turn", _regular("turn", "turned", "turning"), concept="turn"),
    Verb("spin", _regular("spin", "spun", "spinning"), concept="spin"),
    Verb("tilt", _regular("tilt", "tilted", "tilting"), concept="tilt"),
    Verb("flip", _regular("flip", "flipped", "flipping"), concept="flip"),
    Verb("stack", _regular("stack", "stacked", "stacking"), goal="stack"),
    Verb("pile", _regular("pile", "piled", "piling"), goal="pile"),
    Verb("line", ("line up", "lines up", "lined up", "lining up", "line", "lines", "lined", "lining"), goal="row"),
    Verb("build", _regular("build", "built", "building")),
    Verb("make", _regular("make", "made", "making")),
    Verb("form", _regular("form", "formed", "forming")),
    Verb("create", _regular("create", "created", "creating")),
    Verb("arrange", _regular("arrange", "arranged", "arranging")),
)
"""Action verbs. A verb with neither `concept` nor `goal` is a plain motion verb."""

PATHS: tuple[Entry, ...] = (
    Entry("around", ("around", "round", "all around", "all the way around")),
    Entry("toward", ("toward", "towards", "closer to", "nearer to", "nearer", "closer")),
    Entry("away_from", ("away from", "farther from", "further from", "far away from", "further away from",
                        "farther away from", "far from")),
    Entry("past", ("past", "beyond", "by past")),
    Entry("next_to", ("next to", "right next to", "beside", "besides", "alongside", "adjacent to", "by the side of")),
    Entry("against", ("against", "up against", "right against")),
    Entry("on", ("on", "onto", "on top of", "on to", "atop", "upon")),
    Entry("off", ("off", "off of")),
    Entry("behind", ("behind", "in back of", "at the back of")),
    Entry("in_front_of", ("in front of",)),
    Entry("left_of", ("left of", "to the left of", "on the left of", "at the left of", "on the left side of", "to the left side of")),
    Entry("right_of", ("right of", "to the right of", "on the right of", "at the right of", "on the right side of", "to the right side of")),
    Entry("near", ("near", "near to", "close to", "nearby", "close by")),
    Entry("between", ("between", "in between")),
    Entry("along", ("along",)),
    Entry("across", ("across",)),
    Entry("through", ("through",)),
    Entry("over", ("over", "above", "over the top of")),
    Entry("under", ("under", "below", "beneath", "underneath")),
    Entry("to", ("to", "up to", "over to")),
    Entry("from", ("from",)),
    Entry("north_of", ("north of", "to the north of")),
    Entry("south_of", ("south of", "to the south of")),
    Entry("east_of", ("east of", "to the east of")),
    Entry("west_of", ("west of", "to the west of")),
    Entry("northeast_of", ("northeast of", "north east of", "to the northeast of", "to the north east of")),
    Entry("northwest_of", ("northwest of", "north west of", "to the northwest of", "to the north west of")),
    Entry("southeast_of", ("southeast of", "south east of", "to the southeast of", "to the south east of")),
    Entry("southwest_of", ("southwest of", "south west of", "to the southwest of", "to the south west of")),
)
"""Path and relation adjuncts; the id is the canonical path of a predicate."""

DYNAMIC_PATHS = frozenset({"around", "toward", "away_from", "past", "along", "across", "through", "over", "under", "between"})
"""Paths that describe the whole motion, not only where it ends; a demonstration step
(Move) never has one."""

PAIR_PATHS = frozenset({"between"})
"""Paths whose ground is two things ("between the red block and the green block"): the request
binds both, as the roles landmark and landmark2."""

LANDMARK_ROLES = ("landmark", "landmark2")
"""The roles of what a path relates to: the landmark, and the second ground of a path of two."""

RELATION_CARDIR: Mapping[str, str] = {
    "north_of": "n", "south_of": "s", "east_of": "e", "west_of": "w",
    "northeast_of": "ne", "northwest_of": "nw", "southeast_of": "se", "southwest_of": "sw",
    "left_of": "w", "right_of": "e", "behind": "n", "in_front_of": "s",
}
"""Relations that name a cardinal direction (cardir of the theme seen from the landmark)."""

DIRECTIONS: tuple[Entry, ...] = (
    Entry("n", ("north", "northward", "northwards", "forward", "forwards", "away from me", "up", "to the north")),
    Entry("s", ("south", "southward", "southwards", "toward me", "towards me", "closer to me", "down", "to the south")),
    Entry("e", ("east", "eastward", "eastwards", "right", "rightward", "rightwards", "to the right", "to the east")),
    Entry("w", ("west", "westward", "westwards", "left", "leftward", "leftwards", "to the left", "to the west")),
    Entry("ne", ("northeast", "north east")),
    Entry("nw", ("northwest", "north west")),
    Entry("se", ("southeast", "south east")),
    Entry("sw", ("southwest", "south west")),
)
"""Bare directions of a relative move ('move it left'), as cardir values (DESIGN.md)."""

DIRECTION_WORDS: Mapping[str, str] = {
    "n": "north", "s": "south", "e": "east", "w": "west",
    "ne": "northeast", "nw": "northwest", "se": "southeast", "sw": "southwest",
}
"""A direction as the agent says it back."""

RELATION_WORDS: Mapping[str, str] = {
    "north_of": "to the north of", "south_of": "to the south of", "east_of": "to the east of",
    "west_of": "to the west of", "northeast_of": "to the northeast of", "northwest_of": "to the northwest of",
    "southeast_of": "to the southeast of", "southwest_of": "to the southwest of", "left_of": "to the left of",
    "right_of": "to the right of", "behind": "behind", "in_front_of": "in front of", "next_to": "next to",
    "near": "near", "against": "against", "to": "to", "on": "on", "off": "off", "toward": "toward",
    "away_from": "away from", "past": "past", "around": "around",
}
"""A relation (path id) as the agent says it back: 'to the west of'."""

CARDINAL_WORDS: Mapping[str, str] = {
    "north": "north_of", "south": "south_of", "east": "east_of", "west": "west_of",
    "northeast": "northeast_of", "northwest": "northwest_of", "southeast": "southeast_of",
    "southwest": "southwest_of", "left": "left_of", "right": "right_of",
}
"""Words that name a side in 'to its east', 'to the left of it': the relation they make."""

MANNERS: tuple[Entry, ...] = (
    Entry("clockwise", ("clockwise", "clock wise", "clockwise direction")),
    Entry("counterclockwise", ("counterclockwise", "counter-clockwise", "counter clockwise", "anticlockwise",
                               "anti-clockwise", "anti clockwise", "counterclockwise direction")),
    Entry("slowly", ("slowly", "slow", "gently")),
    Entry("quickly", ("quickly", "quick", "fast", "rapidly")),
    Entry("back_and_forth", ("back and forth", "to and fro", "back and forward")),
    Entry("straight", ("straight", "in a straight line", "directly", "straight ahead")),
)
"""Manners; a concept name is path + manner, e.g. 'around clockwise'."""

COLOURS: tuple[Entry, ...] = (
    Entry("red", ("red",)),
    Entry("green", ("green",)),
    Entry("blue", ("blue",)),
    Entry("yellow", ("yellow",)),
    Entry("orange", ("orange",)),
    Entry("purple", ("purple", "violet")),
    Entry("pink", ("pink",)),
    Entry("white", ("white",)),
    Entry("black", ("black",)),
    Entry("grey", ("grey", "gray")),
    Entry("brown", ("brown",)),
)
"""Block colours; the id is the colour of a scene object."""

NOUNS: tuple[Entry, ...] = (
    Entry("block", ("block", "blocks", "cube", "cubes", "box", "boxes", "brick", "bricks", "piece", "pieces", "object", "objects")),
    Entry("one", ("one", "ones")),
)
"""Nouns for blocks; 'one' is the anaphoric noun of 'the green one'."""

PLURAL_NOUNS = frozenset({"blocks", "cubes", "boxes", "bricks", "pieces", "objects", "ones"})

SHAPES: tuple[Entry, ...] = (
    Entry("row", ("row", "rows", "line", "lines")),
    Entry("stack", ("stack", "stacks", "tower", "towers")),
    Entry("column", ("column", "columns")),
    Entry("pile", ("pile", "piles")),
)
"""Multi-object goals; the id is the concept name of the goal ('row', 'stack')."""

NUMBERS: Mapping[str, int] = {
    "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8,
    "nine": 9, "ten": 10, "a couple of": 2, "a pair of": 2, "both": 2,
}
"""Counts in words."""

DETERMINERS: Mapping[str, str] = {
    "the": "the", "a": "a", "an": "a", "that": "that", "this": "this", "these": "these",
    "those": "those", "all": "all", "all the": "all", "all of the": "all", "every": "all", "each": "all",
    "some": "some", "both": "both", "both the": "both", "both of the": "both", "its": "its", "their": "their",
}
"""Determiners, with the canonical one kept on a referring expression."""

PRONOUNS: Mapping[str, str] = {
    "it": "it", "that": "it", "this": "it", "that one": "it", "this one": "it", "itself": "it",
    "them": "them", "they": "them", "those": "them", "these": "them",
    "the other one": "other", "the other": "other", "the other block": "other", "another one": "other",
    "the other cube": "other",
}
"""Anaphora: 'it' is the last mentioned object, 'other' the one not yet mentioned, 'them' a set."""

FILLERS: tuple[str, ...] = (
    "please", "can you", "could you", "would you", "will you", "can you please", "could you please",
    "would you please", "i want you to", "i would like you to", "i'd like you to", "i need you to",
    "try to", "go ahead and", "now", "then", "next", "ok", "okay", "so", "and", "and then", "let's", "let us",
    "just", "um", "uh", "well", "hey", "alright", "all right", "also", "again", "now please", "kindly",
    "show me how to", "show me how you", "how about you", "why don't you", "why do not you", "you can",
    "i want to", "we will", "you should", "the way", "a bit", "a little", "a little bit", "slightly",
    "that is", "that's", "which is", "who is", "is", "of", "with", "out of", "using", "in", "into", "there", "here", "position", "location", "side", "?", ".", ",", "!",
)
"""Words and phrases with no content of their own for the parser (it skips them)."""

COMMANDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("cancel", ("cancel", "cancel that", "cancel it", "never mind", "nevermind", "forget it", "forget that",
                "stop", "stop that", "stop it", "abort", "start over", "let us start over", "quit")),
    ("again", ("show it again", "show me again", "show me that again", "show that again", "do it again",
               "do that again", "again", "one more time", "repeat", "repeat that", "repeat it",
               "show me one more time", "can you show it again", "could you show it again",
               "can you do it again", "please show it again",
               # what a newcomer says after the first performance (trial): the same again, elsewhere
               "do it in a new scene", "do it again in a new scene", "now do it in a new scene",
               "do it in another scene", "do it in a different scene", "try it in a new scene", "try it again",
               "try again", "do it somewhere else", "show me in a new scene", "can you do it in a new scene",
               "do it again somewhere else", "do it with the blocks somewhere else")),
    ("enough", ("that is enough questions", "enough questions", "enough", "that is enough",
                "no more questions", "stop asking", "stop asking questions", "that will do",
                "that is enough for now", "ok that is enough", "enough already", "you can stop asking")),
    ("forget", ("forget {arg}", "forget about {arg}", "forget the word {arg}", "forget what {arg} means",
                "unlearn {arg}", "delete {arg}", "delete the concept {arg}", "remove {arg}")),
    ("explain", ("what does {arg} mean", "what do you mean by {arg}", "what is {arg}", "explain {arg}",
                 "tell me about {arg}", "what do you know about {arg}", "how do you {arg}",
                 "what does it mean to {arg}", "describe {arg}", "define {arg}")),
    ("list", ("what do you know", "what have you learned", "what have you learnt", "what did you learn",
              "what can you do", "what do you know how to do", "list concepts", "list what you know",
              "what concepts do you know", "what words do you know", "what actions do you know",
              "show me what you know")),
    ("done", ("done", "i am done", "we are done", "that is it", "finished", "i am finished", "all done",
              "there you go", "that is all", "ok done", "i have finished", "that is the end", "there")),
    ("undo", ("undo", "undo that", "undo it", "undo the last move", "undo the last one", "undo my last move",
              "take that back", "take it back", "take back the last move", "take back that move",
              "scratch that", "oops", "oops undo",
              "go back", "go back one", "go back one move", "back one move", "one move back")),
    ("another", ("here is another one", "here is another", "another one", "here is one more",
                 "let me show you again", "let me show you another one", "i will show you again",
                 "i will show you another one", "another demonstration", "here is another demonstration",
                 "watch this one too", "i have another one", "let me show you once more")),
    ("help", ("help", "help me", "what can i say", "how does this work", "what should i say", "i need help",
              "how do i show you", "how do i show it", "how do i show you that", "how can i show you",
              "how do i teach you", "how can i teach you", "how do i demonstrate", "how do i demonstrate it",
              "how do i do that", "how do i do this", "what do i do", "what do i do now", "what now",
              "what can i do", "what do i type", "what should i type", "how does it work", "instructions",
              "show me the commands", "commands", "i do not know what to do", "i am lost", "how do i start",
              "how", "how so", "how do i do it", "how should i show you", "how do i show you how",
              "what should i do", "what do you want me to do", "what do i do next", "show you how")),
    ("greet", ("hello", "hi", "hey", "hi there", "hello there", "hey there", "good morning", "good afternoon",
               "good evening", "greetings", "howdy", "hiya", "hello robot", "hi robot", "nice to meet you")),
    ("scene", ("what blocks are there", "what blocks do you see", "which blocks are there", "what do you see",
               "what can you see", "what is on the table", "what is there", "describe the scene",
               "describe the table", "where are the blocks", "what blocks are on the table", "which blocks do you see",
               "what blocks do you have", "what objects are there", "list the blocks", "show me the scene",
               "what does the table look like", "look at the table", "where is {arg}", "where are {arg}",
               "where is {arg} now", "can you see {arg}", "do you see {arg}",
               # what stands beside a block (only when the rest names a block: nlu.parse)
               "what is next to {arg}", "what is near {arg}", "what is beside {arg}", "what is close to {arg}",
               "what is around {arg}", "which block is next to {arg}", "which blocks are next to {arg}",
               "what blocks are next to {arg}", "which block is near {arg}", "what is by {arg}")),
    ("thanks", ("thanks", "thank you", "thanks a lot", "thank you very much", "thanks very much", "cheers")),
    # praise for what the agent did: "well done" is not the demonstration's "done" (nlu.parse)
    ("praise", ("well done", "nicely done", "good job", "great job", "nice job", "nice work", "good work",
                "great work", "nice one", "well done robot", "good robot", "bravo", "that was great",
                "that was good", "that was perfect", "that was very good", "you did it", "excellent work",
                "awesome job", "perfectly done", "well played")),
    ("bye", ("bye", "goodbye", "good bye", "bye bye", "see you", "see you later", "good night", "i am leaving",
             "i have to go")),
    ("clarify", ("what do you mean", "what do you mean by that", "what does that mean", "what does it mean",
                 "what is that supposed to mean", "i do not understand", "i do not understand the question",
                 "i do not get it", "i do not follow", "what", "huh", "pardon", "sorry what", "come again",
                 "can you explain", "can you explain that", "explain that", "explain please", "explain the question",
                 "what are you asking", "what are you asking me", "i do not understand what you mean",
                 "say that another way", "can you say that another way", "in other words", "meaning what",
                 "why", "why do you ask", "why do you want to know", "why is that", "why does that matter")),
    ("recap", ("what did you do", "what did you just do", "what have you done", "what did you do there",
               "how did you do it", "how did you do that", "how did it go", "what happened", "describe what you did",
               "tell me what you did", "what did you just do there", "did it work", "what did you show me")),
)
"""Dialogue commands: kind -> templates on normalised text (lower case, contractions
expanded, punctuation removed, see nlu.text.normalise); '{arg}' captures the rest."""

COMMAND_KINDS = tuple(kind for kind, _ in COMMANDS)

def _check_unique(kind: str, entries: Iterable[Entry]) -> dict[str, str]:
    """phrase -> id, failing on a duplicate id or a phrase listed under two ids."""
    seen_ids: set[str] = set()
    out: dict[str, str] = {}
    for entry in entries:
        if entry.id in seen_ids:
            raise LexiconError(f"duplicate {kind} id {entry.id!r}")
        seen_ids.add(entry.id)
        for phrase in entry.phrases:
            if phrase in out and out[phrase] != entry.id:
                raise LexiconError(f"{kind} phrase {phrase!r} is listed under {out[phrase]!r} and {entry.id!r}")
            out[phrase] = entry.id
    return out


SETUP_LEMMAS = frozenset({"start", "begin", "beginning", "outset"})
"""Lemmas (spaCy's, so 'starts', 'started', 'began' too) that make a typed move say where the
demonstration begins: 'it starts to the north of the blue block', 'begin with it to its west',
'at the start it is next to the blue block'. The block is put there before the recording starts
(nlu.parse `Move.setup`). Kept out of the speech grammar's tables (all_phrases)."""
SETUP_ADVERBS = frozenset({"first", "firstly", "initially", "beforehand"})
"""Adverbs with the same meaning ('first put the red block to the north of the blue block'),
read as such only where spaCy tags them as adverbs ('the first block' is no setup)."""
SETUP_FORMS = frozenset({"first", "firstly", "initially", "start", "starts", "started", "starting", "begin", "begins",
                         "began", "begun", "beginning"})
"""The setup words as typed, for telling a slip of one ('frist', 'strats') from a word the lexicon lacks."""
SETUP_AROUND = frozenset({"to", "at", "the", "in", "before", "you", "we", "i", "with", "off", "out", "from", "by", "of"})
"""Words that go with a setup word and add nothing ('to start with', 'before you begin', 'at the
start', 'start off with it ...')."""


PATH_PHRASES = _check_unique("path", PATHS)
"""phrase -> canonical path id."""
DIRECTION_PHRASES = _check_unique("direction", DIRECTIONS)
MANNER_PHRASES = _check_unique("manner", MANNERS)
COLOUR_PHRASES = _check_unique("colour", COLOURS)
NOUN_PHRASES = _check_unique("noun", NOUNS)
SHAPE_PHRASES = _check_unique("shape", SHAPES)
VERB_FORMS: dict[str, str] = _check_unique("verb", (Entry(v.lemma, v.forms) for v in VERBS))
"""surface form -> verb lemma."""
VERB_BY_LEMMA: dict[str, Verb] = {v.lemma: v for v in VERBS}

PATH_IDS = tuple(e.id for e in PATHS)
MANNER_IDS = tuple(e.id for e in MANNERS)
COLOUR_IDS = tuple(e.id for e in COLOURS)
SHAPE_IDS = tuple(e.id for e in SHAPES)


def all_phrases() -> tuple[str, ...]:
    """Every phrase of every table (commands with '{arg}' removed), sorted."""
    phrases: set[str] = set()
    for verb in VERBS:
        phrases.update(verb.forms)
    for table in (PATHS, DIRECTIONS, MANNERS, COLOURS, NOUNS, SHAPES):
        for entry in table:
            phrases.update(entry.phrases)
    phrases.update(NUMBERS)
    phrases.update(DETERMINERS)
    phrases.update(PRONOUNS)
    phrases.update(FILLERS)
    for _, templates in COMMANDS:
        phrases.update(" ".join(t.replace("{arg}", " ").split()) for t in templates)
    for kind_phrases in ANSWER_PHRASES.values():
        phrases.update(kind_phrases)
    return tuple(sorted(p for p in phrases if p.strip()))


def all_words() -> tuple[str, ...]:
    """The whole vocabulary as single lower-case words (for speech grammars), sorted.

    Hyphenated words are split ("counter-clockwise" gives "counter" and "clockwise"), as a
    recogniser writes them; the contracted forms people say ("don't", "that's", "dunno") are
    included next to their expansions.
    """
    words: set[str] = set(SPOKEN_CONTRACTIONS)
    for phrase in all_phrases():
        words.update(phrase.replace("-", " ").split())
    return tuple(sorted(w for w in words if re.fullmatch(r"[a-z0-9']+", w)))


SPOKEN_CONTRACTIONS = (
    "don't", "doesn't", "didn't", "isn't", "aren't", "wasn't", "won't", "can't", "couldn't", "shouldn't",
    "wouldn't", "haven't", "i'm", "i'd", "i've", "it's", "that's", "what's", "let's", "there's", "you're",
    "dunno", "nope", "yep",
)
"""Contracted words as a recogniser spells them, for the speech grammar."""


def is_known_word(word: str) -> bool:
    """Whether one lower-case word is in the vocabulary."""
    return word.lower() in _known_words()


_KNOWN: frozenset[str] | None = None


def _known_words() -> frozenset[str]:
    global _KNOWN
    if _KNOWN is None:
        extra = {"i", "you", "me", "we", "us", "my", "your", "what", "how", "do", "does", "did", "is", "are",
                 "was", "be", "not", "no", "yes", "mean", "means", "know", "can", "should", "shall", "will",
                 "would", "could", "want", "like", "need", "way", "to", "of", "by", "at", "for", "as",
                 "top", "front", "back", "bit", "little", "times", "time", "twice", "once", "block", "other",
                 "another", "same", "new", "first", "second", "last", "table", "here", "there", "thing", "things"}
        _KNOWN = frozenset(all_words()) | frozenset(extra)
    return _KNOWN
