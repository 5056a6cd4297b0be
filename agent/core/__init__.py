"""The learning core: pure functions over numpy arrays and frozen values (no I/O)."""
