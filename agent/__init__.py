"""showme: learn primitive actions from a demonstration and a few yes/no questions."""

__version__ = "0.1.0"
