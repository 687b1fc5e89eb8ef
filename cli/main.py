"""`rewind`: the toolkit's command line."""

from __future__ import annotations

import argparse
import logging
import sys

from cli import (benchmark_cmd, body_cmd, clip_cmd, evaluate_cmd, profiles_cmd, rig_cmd, serve_cmd, synth_cmd,
                 tracker_cmd, vision_cmd)
from cli.common import run_guarded

COMMANDS = (body_cmd, evaluate_cmd, synth_cmd, rig_cmd, clip_cmd, tracker_cmd, vision_cmd, benchmark_cmd, profiles_cmd,
            serve_cmd)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rewind",
        description="Real-time egocentric whole-body tracking with identity enrolment (REWIND).",
        epilog="Run `rewind COMMAND --help` for what each command does and its flags.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    args = build_parser().parse_args(argv)
    try:
        return run_guarded(f"rewind {args.command}", args.run, args)
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
