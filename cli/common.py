"""What every command shares: error reporting, JSON output, the body-model flags."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Callable

EXIT_USAGE = 2


class CommandError(Exception):
    """A problem with the user's input: printed as one line, exit code 2."""


def print_json(obj: Any) -> None:
    """One line of strict JSON. NaN is not JSON: a value that cannot be computed must be
    null with its reason, so a non-finite number here is a bug, reported as such."""
    try:
        text = json.dumps(obj, allow_nan=False)
    except ValueError:
        raise RuntimeError("a result is not a finite number, which JSON cannot hold (a bug: please report it)") from None
    sys.stdout.write(text + "\n")


def add_body_model_flags(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("body model")
    group.add_argument(
        "--body-model",
        choices=("anny", "smplx"),
        default="anny",
        help="parametric body: anny (embedded, default) or smplx (needs --model-dir)",
    )
    group.add_argument(
        "--model-dir",
        metavar="DIR",
        help="folder with your licensed SMPL-X files (SMPLX_NEUTRAL.npz ...), for --body-model smplx",
    )


def run_guarded(prog: str, run: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a command; bad input becomes `prog: error: message` and exit code 2."""
    try:
        return run(args)
    except (CommandError, ValueError, FileNotFoundError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
