"""What the README promises a newcomer about the command line holds."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from body import skeleton
from body.identity import IdentityPrior, canonicalize
from cli.main import main as rewind_main
from enroll.store import ProfileStore
from tracker.pipeline import MODELS

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()


def _entry(start: str) -> str:
    """The README's Commands entry that begins with `start`."""
    block = README[README.index("## Commands"):README.index("## Your own recording")]
    return block[block.index(start):].split("\n\n", 1)[0]


def test_the_readme_names_the_shipped_models_of_track():
    entry = _entry("rewind track CLIP_DIR")
    assert all(f"`{name}`" in entry for name in MODELS) and "--no-hands" in entry


def test_smplx_without_its_package_is_a_message_naming_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "smplx", None)  # as if the extra were not installed
    monkeypatch.delitem(sys.modules, "body.models.smplx_model", raising=False)
    assert rewind_main(["body", "--height", "1.7", "--body-model", "smplx", "--model-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'pip install -e ".[smplx]"' in err and "Traceback" not in err
    assert 'pip install -e ".[smplx]"' in README


def test_only_the_commands_that_take_body_model_are_said_to(capsys):
    for command in ("body", "track", "evaluate"):
        with pytest.raises(SystemExit):
            rewind_main([command, "--help"])
        assert ("--body-model" in capsys.readouterr().out) == (command == "body")
    assert "`rewind body` and `enroll` take `--body-model smplx --model-dir DIR`" in " ".join(README.split())


def test_profiles_show_prints_what_the_readme_says(tmp_path, capsys):
    prior = IdentityPrior(height_m=1.7, body_model="anny", shape_names=("a",), shape=(0.5,),
                          bone_lengths=np.full(len(skeleton.BONES), 0.1),
                          exemplars=canonicalize(np.random.default_rng(0).normal(size=(10, 56, 3))))
    profile = ProfileStore(tmp_path).add(prior, name="sam", summary={"photos_used": 10, "seconds": 3.0})
    assert rewind_main(["profiles", "show", profile.id, "--store", str(tmp_path)]) == 0
    keys = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert keys == ["id", "name", "height_m", "num_exemplars", "created", "photos_used", "seconds"]
    assert rewind_main(["profiles", "show", profile.id, "--store", str(tmp_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["identity"]["format"] == "rewind.identity/1"
    entry = _entry("rewind profiles list")
    assert "name, height, number of exemplars, creation time and enrolment summary" in " ".join(entry.split())
    assert "--json the whole profile" in " ".join(entry.split())


def test_the_stream_handshake_and_the_viz_answer_are_documented():
    stream = (REPO / "api" / "stream.py").read_text()
    assert 'send_json({"ready": True, **setup})' in stream
    assert ('{"model": model, "prior": cascade.prior if use else "none", "input": inputs, "hold_bone_lengths": hold}'
            in " ".join(stream.split()))
    assert ('`{"ready": true, "model": ..., "prior": ..., "input": ..., "hold_bone_lengths": ...}`'
            in " ".join(README.split()))
    assert "viz_mp4_base64" in (REPO / "api" / "app.py").read_text() and "-F viz=true" in README
    assert "`viz_mp4_base64`" in README


def test_synth_clip_rig_and_json_are_documented():
    entry = _entry("rewind synth clip")
    assert "--rig JSON" in entry and "--json prints" in entry


CPU_INDEX = "https://download.pytorch.org/whl/cpu"


@pytest.mark.parametrize("index, install", [
    (None, "pip install torch==2.13.0 &&"),
    (CPU_INDEX, f"pip install --index-url {CPU_INDEX} torch==2.13.0"),
])
def test_ci_takes_torch_from_the_index_the_readme_names(tmp_path, index, install):
    (tmp_path / ".ci").mkdir()
    shutil.copy(REPO / ".ci" / "run", tmp_path / ".ci" / "run")  # a copy: a real run would replace .venv
    shutil.copy(REPO / "README.md", tmp_path / "README.md")
    env = {k: v for k, v in os.environ.items() if k != "REWIND_TORCH_INDEX"} | (
        {"REWIND_TORCH_INDEX": index} if index else {})
    out = subprocess.run(["bash", str(tmp_path / ".ci" / "run"), "--dry-run"], capture_output=True, text=True,
                         env=env, check=True).stdout
    assert install in out and "python -m pytest -q" in out
    assert f"pip install torch==2.13.0 --index-url {CPU_INDEX}" in README


def test_the_expected_results_beside_the_main_command_are_the_benchmarks():
    report = json.loads((REPO / "benchmarks" / "results" / "sample_clip.json").read_text())
    keys = ("mpjpe_body", "pa_mpjpe_body", "mpjpe_hand", "pa_mpjpe_hand", "bone_err", "foot_skate", "foot_height_err")
    measured = [" | ".join(f"{row[k]:.1f} ± {row[k + '_sd']:.1f}" for k in keys) for row in report["rows"]]
    table = README[README.index("| `rewind track samples/clip ...` |"):].split("\n\n")[0].splitlines()[2:]
    assert [line.split(" | ", 1)[1].rstrip(" |") for line in table] == measured
