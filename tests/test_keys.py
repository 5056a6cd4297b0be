"""Key expressions of API v1 (agent/bus/keys.py)."""

from __future__ import annotations

import pytest

from agent.bus.keys import ANY, ROLES, TEMPLATES, BadId, Keys, check_id, slug


@pytest.mark.parametrize("root", ["showme", "acme/robots/showme"])
def test_keys_every_key_under_root_and_parses_back(root):
    keys = Keys(root)
    built = {
        "alive": keys.alive("sim", "box-1"), "info": keys.info("agent", "a1"),
        "dialogue_start": keys.dialogue_start(), "dialogue_input": keys.dialogue_input("s1"),
        "dialogue_turn": keys.dialogue_turn("s1"), "dialogue_state": keys.dialogue_state("s1"),
        "dialogue_end": keys.dialogue_end(), "audio": keys.audio("mic_0"),
        "asr_transcribe": keys.asr_transcribe(), "asr_partial": keys.asr_partial("s1"),
        "asr_transcript": keys.asr_transcript("s1"), "tts_audio": keys.tts_audio("s1"),
        "scene_poses": keys.scene_poses(), "demo": keys.demo("s1"), "sim_reset": keys.sim_reset(),
        "sim_state": keys.sim_state(), "sim_execute": keys.sim_execute(), "sim_drag": keys.sim_drag(),
        "concepts": keys.concepts(),
        "concept": keys.concept("slide_around"), "error": keys.error("tracker", "none"),
        "dialogue_start_as": keys.dialogue_start_as("alice"), "dialogue_end_as": keys.dialogue_end_as("alice"),
        "dialogue_teach_as": keys.dialogue_teach_as("alice"),
        "dialogue_progress": keys.dialogue_progress("alice-1"), "replica_session": keys.replica_session("s1"),
        "replica_concept": keys.replica_concept("around"), "replica_sync": keys.replica_sync(),
        "dialogue_understood": keys.dialogue_understood("s1"), "dialogue_performance": keys.dialogue_performance("s1"),
        "dialogue_setup": keys.dialogue_setup("s1"),
    }
    assert set(built) == set(TEMPLATES), "every template has a builder and a case here"
    for name, key in built.items():
        assert key.startswith(f"{root}/v1/")
        assert keys.parse(key)[0] == name
    assert keys.parse(keys.alive("sim", "box-1")) == ("alive", {"role": "sim", "instance": "box-1"})
    assert built["scene_poses"] == f"{root}/v1/scene/poses"
    assert keys.session_all("s1") == f"{root}/v1/*/*/s1"  # turn, state, error, transcripts, records of s1


@pytest.mark.parametrize("bad", ["Red", "a b", "a/b", "*", "**", "", "x$", "é", None, 3])
def test_keys_bad_ids_are_refused_with_the_pattern(bad):
    with pytest.raises(BadId, match=r"\[a-z0-9_-\]\+"):
        Keys().dialogue_input(bad)
    with pytest.raises(KeyError):  # KeyError-ish, and a ValueError too
        check_id(bad)


@pytest.mark.parametrize("root", ["", "a//b", "/showme", "showme/", "sh*w", "a b", "x/$y"])
def test_keys_bad_roots_are_refused(root):
    with pytest.raises(BadId, match="key root"):
        Keys(root)


def test_keys_unknown_role_lists_the_roles():
    with pytest.raises(BadId, match=", ".join(ROLES)):
        Keys().alive("robot", "x")


def test_keys_any_gives_a_wildcard_chunk_and_text_star_does_not():
    keys = Keys()
    assert keys.dialogue_input(ANY) == "showme/v1/dialogue/input/*"
    assert keys.alive(ANY, ANY) == "showme/v1/alive/*/*"
    with pytest.raises(BadId):
        keys.dialogue_input("*")


@pytest.mark.parametrize("key", ["other/v1/scene/poses", "showme/v1/scene/nothing", "showme/v1/alive/robot/x",
                                 "showme/v2/scene/poses", "showme/v1/dialogue/input/A"])
def test_keys_parse_refuses_foreign_keys(key):
    with pytest.raises(BadId):
        Keys().parse(key)


@pytest.mark.parametrize("text,expected", [("Slide around clockwise", "slide_around_clockwise"),
                                           ("lean A against B!", "lean_a_against_b"), ("row-2", "row-2")])
def test_keys_slug_makes_ids(text, expected):
    assert slug(text) == expected
    assert check_id(slug(text)) == expected


def test_keys_slug_of_nothing_fails():
    with pytest.raises(BadId, match="no letters"):
        slug(" !? ")


def test_keys_owner_has_no_dash_and_owns_its_prefixed_sessions():
    from agent.bus.keys import owner_of

    assert Keys().parse(Keys().dialogue_start_as("alice")) == ("dialogue_start_as", {"owner": "alice"})
    with pytest.raises(BadId, match="no '-'"):
        Keys().dialogue_start_as("al-ice")
    assert owner_of("alice-3f2a") == "alice" and owner_of("3f2a") is None and owner_of("alice-") is None
