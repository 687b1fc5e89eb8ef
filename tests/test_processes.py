"""Worker processes exit with their parent (`body.processes`)."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

PARENT = textwrap.dedent("""
    import multiprocessing, sys, time
    from body.processes import exit_with_parent

    def work(ready):
        exit_with_parent(poll_s=0.1)
        ready.set()
        time.sleep(60)

    if __name__ == "__main__":
        context = multiprocessing.get_context("spawn")
        ready = context.Event()
        child = context.Process(target=work, args=(ready,))
        child.start()
        ready.wait(30)
        print(child.pid, flush=True)
        time.sleep(60)
""")


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"  # a zombie has exited; only its reaping is left


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process states from /proc")
def test_a_worker_exits_when_its_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(REPO)})
    child = int(parent.stdout.readline())  # printed once the child watches its parent
    time.sleep(0.3)
    assert _running(child)  # it does not exit while its parent lives
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while _running(child) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _running(child)
