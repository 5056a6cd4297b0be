"""Understanding: audio, speech recognition, parsing, answers, the lexicon."""
