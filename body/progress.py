"""Progress bars for long jobs: shown on a terminal only, so a redirected stderr (a log
file, a CI job) gets no carriage-return debris."""

from __future__ import annotations

import sys


def progress_bar(*args, disable: bool = False, **kwargs):
    """`tqdm.tqdm(*args, **kwargs)`, disabled unless its stream (`file`, default stderr)
    is a terminal."""
    from tqdm import tqdm

    stream = kwargs.get("file") or sys.stderr
    interactive = bool(getattr(stream, "isatty", lambda: False)())
    return tqdm(*args, disable=disable or not interactive, **kwargs)
