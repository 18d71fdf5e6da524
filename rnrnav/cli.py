"""Entry point of `rnrnav`: builds the subcommands and turns user errors into one line, exit 2."""

from __future__ import annotations

import argparse
import sys

from recorders import __version__
from recorders.errors import UserInputError
from rnrnav.commands import (eval_cmd, evaltraj_cmd, export_cmd, import_cmd, inspect_cmd, localize_cmd, map_cmd,
                             merge_cmd, navigate_cmd, poses_cmd, record_cmd, recover_cmd, report_cmd, sim_cmd, slice_cmd, train_cmd,
                             view_cmd)

COMMANDS = (import_cmd, record_cmd, sim_cmd, inspect_cmd, recover_cmd, view_cmd, merge_cmd, slice_cmd, export_cmd, poses_cmd,
            evaltraj_cmd, train_cmd, map_cmd, eval_cmd, localize_cmd, navigate_cmd, report_cmd)
EXIT_USER_ERROR = 2


def _has_default(action: argparse.Action) -> bool:
    """An option whose default says something (0 does; None, a False flag and --help do not)."""
    return bool(action.option_strings) and not any(action.default is v for v in (None, False, argparse.SUPPRESS))


class DefaultsFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default (`sim --seconds` ... (default: 60.0)), unless it has none
    worth showing or the help already names it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if _has_default(action) and "default" not in text and "%(default)" not in text:
            text += " (default: %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """The parser of every (sub)command: defaults shown in --help."""

    def __init__(self, *args, **kwargs) -> None:
        if kwargs.get("formatter_class") in (None, argparse.HelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
            kwargs["formatter_class"] = DefaultsFormatter
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        """A usage mistake is one line (the command and the problem) and exit 2, like every user error."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def add_argument(self, *args, **kwargs) -> argparse.Action:
        action = super().add_argument(*args, **kwargs)
        if not action.help and _has_default(action):
            action.help = "(default: %(default)s)"  # an option without help still shows its default
        return action


def _describe(parser: argparse.ArgumentParser) -> None:
    """A subcommand registered with only `help=` gets it as its description, so its --help says what it does."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, child in action.choices.items():
                if not child.description and helps.get(name):
                    child.description = helps[name][0].upper() + helps[name][1:] + "."
                _describe(child)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="rnrnav", description="RNR-Nav workbench: sessions, maps, localization, reports.")
    parser.add_argument("--version", action="version", version=f"rnrnav {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    _describe(parser)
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
