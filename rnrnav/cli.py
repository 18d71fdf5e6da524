"""Entry point of `rnrnav`: builds the subcommands and turns user errors into one line, exit 2."""

from __future__ import annotations

import argparse
import sys

from recorders import __version__
from recorders.errors import UserInputError
from rnrnav.commands import (eval_cmd, evaltraj_cmd, export_cmd, import_cmd, inspect_cmd, map_cmd, merge_cmd, poses_cmd,
                             record_cmd, recover_cmd, sim_cmd, slice_cmd, train_cmd, view_cmd)

COMMANDS = (import_cmd, record_cmd, sim_cmd, inspect_cmd, recover_cmd, view_cmd, merge_cmd, slice_cmd, export_cmd, poses_cmd,
            evaltraj_cmd, train_cmd, map_cmd, eval_cmd)
EXIT_USER_ERROR = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rnrnav", description="RNR-Nav workbench: sessions, maps, localization, reports.")
    parser.add_argument("--version", action="version", version=f"rnrnav {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except UserInputError as exc:
        print(f"rnrnav: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError) as exc:
        print(f"rnrnav: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("rnrnav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
