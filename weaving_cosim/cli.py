"""Command-line entry point ``weaving-cosim``.

Each module in ``weaving_cosim.commands`` defines ``register(subparsers)``, adding one subcommand whose
parser has ``func`` set (a callable taking the parsed args and returning an exit code).  Command modules
import their heavy dependencies inside ``func`` so that ``--help`` stays fast.

Ctrl-C (SIGINT) and SIGTERM stop any command: one line on stderr, exit code 130 / 143
(``weaving_cosim.interrupt``); what an interrupted command leaves on disk is in the README's "Guarantees".
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import __version__, commands
from .interrupt import exit_code, handle_sigterm, sigint_to_main_thread


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="weaving-cosim",
        description="SUMO co-simulation of a safety-assured (MPC + HJI reachability) car in highway weaving.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"{commands.__name__}.{info.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with handle_sigterm(), sigint_to_main_thread():
            return int(args.func(args) or 0)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (``Terminated``)
        code = exit_code(exc)
        print(f"weaving-cosim {args.command}: {'terminated (SIGTERM)' if code == 143 else 'interrupted (SIGINT)'}; "
              f"unfinished results were not saved", file=sys.stderr)
        return code
    except (ValueError, FileNotFoundError) as exc:
        print(f"weaving-cosim {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
