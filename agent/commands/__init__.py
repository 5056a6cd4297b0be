"""Subcommands of `showme`, one module each (see agent/cli.py COMMANDS)."""
