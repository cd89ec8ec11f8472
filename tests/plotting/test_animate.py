"""``smic animate`` as a newcomer meets it: a folder that is no run folder and an .mp4 without
ffmpeg are one-line errors (exit 2), and a GIF of a short model-1 run is written."""

from __future__ import annotations

import pytest

import smic
from smic import cli
from smic.plotting import animate as animate_mod


def _main(capsys, *argv):
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, [line for line in err.splitlines() if line]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert cli.main(["run", "model1-wall", "--out", str(out), "--no-figures",
                     "--set", "sim.t_final=0.2"]) == 0
    return out


def test_a_folder_that_is_no_run_is_one_line(capsys, tmp_path):
    rc, _, err = _main(capsys, "animate", str(tmp_path))
    assert rc == 2 and len(err) == 1
    assert err[0].startswith(f"smic: error: {tmp_path} has no config.toml")


def test_an_mp4_without_ffmpeg_says_what_to_do(capsys, run_folder, monkeypatch):
    from matplotlib import animation

    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    rc, _, err = _main(capsys, "animate", str(run_folder), "--out",
                       str(run_folder / "a.mp4"), "--frames", "2")
    assert rc == 2 and len(err) == 1 and "needs ffmpeg on PATH" in err[0]
    assert not (run_folder / "a.mp4").exists()


def test_a_gif_is_written_with_progress_on_a_terminal(capsys, run_folder, monkeypatch):
    ticks = []
    monkeypatch.setattr(animate_mod, "_progress",
                        lambda n, enabled: ((lambda i, total: ticks.append((i, total))),
                                            lambda: None))
    rc, out, _ = _main(capsys, "animate", str(run_folder), "--frames", "3")
    assert rc == 0 and (run_folder / "animation.gif").stat().st_size > 0
    assert ticks and ticks[-1][0] == ticks[-1][1] - 1  # every frame reported
    files = smic.verify_output(run_folder)  # still complete: the GIF is not vouched for
    assert "animation.gif" not in files and "trajectory.csv" in files
