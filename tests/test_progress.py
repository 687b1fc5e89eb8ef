"""Progress bars draw on a terminal only: a redirected stderr gets no carriage returns."""

import io
import re
from pathlib import Path

from body.progress import progress_bar

REPO = Path(__file__).resolve().parents[1]


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_bar_is_drawn_on_a_terminal_only(monkeypatch):
    monkeypatch.setattr("sys.stderr", io.StringIO())
    assert progress_bar(range(3)).disable
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    for _ in progress_bar(range(3), desc="work"):
        pass
    assert "work" in terminal.getvalue()


def test_a_bar_asked_off_stays_off_on_a_terminal(monkeypatch):
    monkeypatch.setattr("sys.stderr", _Terminal())
    assert progress_bar(range(3), disable=True).disable


def test_every_progress_bar_goes_through_the_helper():
    direct = [str(p.relative_to(REPO)) for folder in ("body", "synth", "vision", "enroll", "tracker", "api", "cli",
                                                      "benchmarks")
              for p in (REPO / folder).rglob("*.py")
              if re.search(r"^\s*(from tqdm|import tqdm)", p.read_text(), re.M) and p.name != "progress.py"]
    assert direct == []
