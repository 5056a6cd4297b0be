"""agent/voice.py: the speech adapter on real zenoh (loopback), real Vosk, real piper."""

import pytest

from agent.bus.messages import AsrTranscript
from agent.bus.node import RemoteError, request, wait_until
from agent.commands.talk import SpokenDialogue, TurnLog
from agent.voice import VoiceNode
from nlg.tts import Speaker
from nlu.audio import decode, load_pcm16k


def test_voice_stream_gets_transcript_turn_and_speech(agent_node, vosk_recognizer, speech_wavs, tmp_path, parser):
    node, client = agent_node
    with Speaker() as speaker, VoiceNode(node.session, node.keys, recognizer=vosk_recognizer, speaker=speaker,
                                         instance="test", learn_from_agent=False, parse=parser.parse) as voice, \
            SpokenDialogue(client, node.keys, out_dir=tmp_path, timeout_s=30) as talk:
        log = TurnLog("request")
        talk.say_pcm(load_pcm16k(speech_wavs["request"]), log)
        (heard,) = log.heard
        assert {"move", "red", "block", "around", "green"} <= set(heard.text.split()) and heard.words
        assert log.agent == ["Can you show me what around means?"]
        (wav,) = log.wavs
        spoken = decode(wav)
        assert spoken.sample_rate == 16000 and spoken.duration_s > 1.0
        # the session got a speech input with its confidence
        assert node.sessions[talk.sid].turn == 1 and voice.heard[-1][0] == talk.sid
        wait_until(lambda: voice.n_spoken == 1, what="one turn spoken")


def test_voice_doubtful_utterance_is_confirmed_first(agent_node, vosk_recognizer, utterance_wav, parser):
    node, client = agent_node
    noisy = load_pcm16k(utterance_wav("move the red block around the green block", noise=0.8))
    clean_yes = load_pcm16k(utterance_wav("yes"))
    with VoiceNode(node.session, node.keys, recognizer=vosk_recognizer, instance="test", learn_from_agent=False,
                   parse=parser.parse), SpokenDialogue(client, node.keys, timeout_s=30, speak=False) as talk:
        log = TurnLog("noisy")
        talk.say_pcm(noisy, log)
        (asked,) = log.agent
        assert asked.startswith("Did you say: ")
        assert node.sessions[talk.sid].turn == 0  # nothing reached the dialogue
        log = TurnLog("yes")
        talk.say_pcm(clean_yes, log)
        assert node.sessions[talk.sid].turn == 1 and log.agent  # the confirmed words went on


def test_voice_transcribe_queryable(agent_node, vosk_recognizer, speech_wavs, utterance_wav, parser):
    node, client = agent_node
    with VoiceNode(node.session, node.keys, recognizer=vosk_recognizer, instance="test", learn_from_agent=False,
                   parse=parser.parse):
        (env,) = request(client, node.keys.asr_transcribe(), payload=speech_wavs["yes"].read_bytes(), timeout_s=30)
        assert isinstance(env.data, AsrTranscript) and env.data.text == "yes" and env.data.is_final
        # with what the dialogue expects, decoded for meaning as a stream would be
        from agent.bus.messages import decode as decode_message

        wav = utterance_wav("make a stack of three blocks").read_bytes()
        (reply,) = list(client.get(f"{node.keys.asr_transcribe()}?expects=utterance", payload=wav, timeout=30))
        assert decode_message(reply.ok.payload.to_bytes()).data.text == "make a stack of three blocks"
        with pytest.raises(RemoteError) as info:
            request(client, node.keys.asr_transcribe(), payload=b"RIFF not a wav", timeout_s=30)
        assert info.value.code == "bad_audio" and "not a readable audio file" in info.value.message


def test_voice_audio_without_attachment_is_reported(agent_node, vosk_recognizer, parser):
    from agent.bus.keys import ANY
    from agent.bus.node import Inbox

    node, client = agent_node
    with VoiceNode(node.session, node.keys, recognizer=vosk_recognizer, instance="test", learn_from_agent=False,
                   parse=parser.parse), \
            Inbox(client, node.keys.error("asr", ANY)) as errors:
        publisher = client.declare_publisher(node.keys.audio("mic_0"))
        wait_until(lambda: publisher.matching_status.matching, 10, "the adapter's audio subscription")
        # The error goes the other way: the client's error subscription must have reached the agent's
        # session too, or the error published there is lost (the race seen under load).
        from agent.bus.node import NO_SESSION

        probe = node.session.declare_publisher(node.keys.error("asr", NO_SESSION))
        wait_until(lambda: probe.matching_status.matching, 10, "the client's error subscription")
        probe.undeclare()
        publisher.put(bytes(3200))  # a put before the subscription has reached this session would be lost
        item = errors.wait_for(lambda i: True, 30, "an asr error")
        publisher.undeclare()
        assert item.message().data.code == "bad_envelope"


def test_voice_running_service_hears_a_zenoh_audio_stream(service_factory, speech_wavs, tmp_path):
    """`showme run --voice` as its own process: a client streams a WAV on audio/<stream_id>
    and the agent answers the spoken request."""
    import json as _json

    import zenoh

    from agent.bus.config import free_port, loopback_config
    from agent.bus.keys import Keys
    from agent.client import Client
    from agent.voice import publish_audio
    from nlu.audio import load_pcm16k

    port = free_port()
    proc = service_factory(port, tmp_path / "c.db", "--voice", "--no-perform", "--no-sim")
    ready = _json.loads(proc.stdout.readline())
    assert ready["voice"] is True
    keys = Keys()
    with zenoh.open(loopback_config(connect=[f"tcp/127.0.0.1:{port}"])) as session, \
            Client(session, keys, timeout_s=60).conversation() as client:
        publish_audio(session, keys.audio("mic1"), load_pcm16k(speech_wavs["request"]), client.sid, source="test")
        turns = client.collect()
    assert any(t.text == "Can you show me what around means?" for t in turns), [t.text for t in turns]


@pytest.mark.parametrize("text,voice", [("yes", "piper"), ("no", "espeak:en-gb"), ("yeah", "espeak:en-us")])
def test_voice_a_yes_or_no_said_when_nothing_was_asked_is_heard_as_one(agent_node, vosk_recognizer, utterance_wav,
                                                                       parser, text, voice):
    """With no question open the request grammar is in use; a plain answer said then is heard as that answer
    and told that nothing was asked, not heard as a request it is not ("yes" heard "move us": "Sorry, I did
    not understand that")."""
    node, client = agent_node
    pcm = load_pcm16k(utterance_wav(text, voice))
    with VoiceNode(node.session, node.keys, recognizer=vosk_recognizer, instance="test", learn_from_agent=False,
                   parse=parser.parse), SpokenDialogue(client, node.keys, timeout_s=30, speak=False) as talk:
        log = TurnLog(text)
        talk.say_pcm(pcm, log)
        assert [h.text for h in log.heard] == [text]
        (reply,) = log.agent
        assert reply.startswith("I have not asked you anything just now."), reply
