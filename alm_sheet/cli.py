"""The ``alm-sheet`` command. Each sub-command lives in its own module with a
``register(subparsers)`` function; this file only wires them together."""

import argparse
import importlib
import sys

from . import __version__
from .errors import AlmSheetError

# One module per group of sub-commands (each defines register(subparsers)).
COMMAND_MODULES = (
    "alm_sheet.commands.core",
    "alm_sheet.commands.board",
    "alm_sheet.commands.prices",
    "alm_sheet.commands.mpc",
    "alm_sheet.commands.spreadsheet",
    "alm_sheet.commands.run",
    "alm_sheet.commands.fit",

    "alm_sheet.commands.fleet",
)


class _DefaultsFormatter(argparse.HelpFormatter):
    """Every option whose help does not already say its default gets ``(default: X)``."""

    def _get_help_string(self, action):
        text = action.help or ""
        shown = action.default not in (None, False, argparse.SUPPRESS) and action.option_strings
        if shown and "default" not in text.lower():
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """The parser of every sub-command (``add_subparsers`` passes its class on to theirs)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)


def build_parser():
    parser = _Parser(
        prog="alm-sheet",
        description="Price-responsive load management for air conditioners.",
    )
    parser.add_argument("--version", action="version", version=f"alm-sheet {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv=None):
    try:
        # Ctrl-C while the sub-commands' modules are imported (a slow first start) is one line too.
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except AlmSheetError as exc:
        print(f"alm-sheet: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("alm-sheet: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (e.g. `alm-sheet ... | head`): stop quietly, as Unix tools do.
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
