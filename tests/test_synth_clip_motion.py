"""`rewind synth clip --motion`: motion-capture files of any dialect into a clip."""

import json

import pytest
from bvh_fixtures import amc_text, asf_text, cmu_walk

from body.clip import load_clip
from cli.main import main as rewind


@pytest.fixture
def cmu(tmp_path):
    (tmp_path / "07.asf").write_text(asf_text())
    (tmp_path / "07_01.amc").write_text(amc_text(cmu_walk(120, 120.0)))
    return tmp_path / "07_01.amc", tmp_path / "07.asf"


@pytest.mark.slow
def test_an_amc_motion_with_its_skeleton_becomes_a_clip(cmu, tmp_path, capsys):
    amc, asf = cmu
    out = tmp_path / "clip"
    argv = ["synth", "clip", "--out", str(out), "--motion", str(amc), "--asf", str(asf), "--style", "none",
            "--no-render", "--json"]
    assert rewind(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 30  # 1 s at 120 fps, resampled to 30
    assert len(load_clip(out).camera_poses) == 30


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--asf", "x.asf"], "--asf applies to --motion"),
        (["--style", "none"], "--style applies to --motion"),
        (["--mapping", "m.json"], "--mapping applies to --motion"),
    ],
)
def test_motion_flags_without_a_motion_are_refused(tmp_path, capsys, extra, message):
    assert rewind(["synth", "clip", "--out", str(tmp_path / "c"), "--no-render", *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_an_amc_without_its_asf_is_refused_with_a_message(cmu, tmp_path, capsys):
    amc, _ = cmu
    assert rewind(["synth", "clip", "--out", str(tmp_path / "c"), "--motion", str(amc), "--no-render"]) == 2
    assert "needs its skeleton: give the .asf file too" in capsys.readouterr().err
