"""Generation: questions, confirmations, explanations, text-to-speech."""
