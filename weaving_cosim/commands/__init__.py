"""Subcommands of ``weaving-cosim``: one module per command, each with ``register(subparsers)``."""
