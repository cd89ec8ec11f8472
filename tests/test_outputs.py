"""Output folders a kill cannot leave half-written, and Ctrl-C that always works (issue 22).

Every file smic writes is replaced atomically; ``summary.json`` is removed first and written
last with the size, SHA-256 and CSV row count of each sibling, so ``smic.verify_output`` /
``smic check`` tell a complete folder from an unfinished or edited one, and ``smic run
DIR/config.toml`` refuses a config that no longer matches its folder.  ``smic.simulate`` stops
within 0.2 s of Ctrl-C with the trajectory so far; ``smic sweep`` keeps and writes the finished
runs and exits 130.

Cost: about 25 s (short runs; three subprocesses of a few seconds each).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import cli
from smic._fileio import atomic_write, file_record

#: a short run: no contact yet, a few hundred steps
SHORT = ["--no-figures", "--set", "sim.t_final=0.05"]
POSIX = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


def _main(capsys, *argv):
    """``smic ARGV`` in this process: (exit status, stdout, stderr)."""
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _finished_run(capsys, out: Path) -> dict:
    rc, _, err = _main(capsys, "run", "model1-wall", "--out", out, *SHORT)
    assert rc == 0, err
    return json.loads((out / "summary.json").read_text())


# -- atomic files -----------------------------------------------------------------------------
def test_a_writer_failing_midway_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "data.csv"
    atomic_write(p, "old\n")

    def half_then_fail(fh):
        fh.write(b"new, half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(p, half_then_fail)
    assert p.read_text() == "old\n"
    assert [f.name for f in tmp_path.iterdir()] == ["data.csv"]
    mask = os.umask(0)
    os.umask(mask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~mask  # as a plain open() would make it


def test_to_csv_writes_the_bytes_savetxt_wrote(tmp_path):
    r = smic.simulate(smic.scenario("model1-wall"), {"sim.t_final": 0.01})
    r.to_csv(tmp_path / "a.csv")
    header = ",".join(["time [s]"] + [f"{c} [{u}]" for c, u in zip(r.channels, r.units)])
    np.savetxt(tmp_path / "b.csv", np.column_stack([r.time, r.data]), delimiter=",",
               header=header, comments="", fmt="%.10g")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert file_record(tmp_path / "a.csv")["rows"] == len(r.time)


# -- the folder and its summary.json ----------------------------------------------------------
def test_summary_vouches_for_each_file_and_check_names_a_cut_csv(capsys, tmp_path):
    summary = _finished_run(capsys, tmp_path)
    files = summary["files"]
    assert set(files) == {"config.toml", "trajectory.csv"}
    assert files["trajectory.csv"]["rows"] == len(np.loadtxt(tmp_path / "trajectory.csv",
                                                             delimiter=",", skiprows=1))
    assert smic.verify_output(tmp_path) == files
    rc, out, _ = _main(capsys, "check", tmp_path)
    assert rc == 0 and "ok" in out
    lines = (tmp_path / "trajectory.csv").read_text().splitlines(keepends=True)
    (tmp_path / "trajectory.csv").write_text("".join(lines[:-3]))  # cut at a row boundary
    with pytest.raises(smic.OutputError, match="trajectory.csv: size") as exc:
        smic.verify_output(tmp_path)
    assert exc.value.problems == [exc.value.problems[0]] and "trajectory.csv" in exc.value.problems[0]
    (tmp_path / "config.toml").unlink()
    rc, _, err = _main(capsys, "check", tmp_path)
    assert rc == 1 and "config.toml: missing" in err and "trajectory.csv: size" in err
    (tmp_path / "summary.json").unlink()
    with pytest.raises(smic.OutputError, match="summary.json: missing: the folder was not "
                                               "finished"):
        smic.verify_output(tmp_path)


def test_a_config_cut_at_any_line_boundary_is_refused(capsys, tmp_path):
    run = tmp_path / "run"
    _finished_run(capsys, run)
    config = run / "config.toml"
    text = config.read_text()
    lines = text.splitlines(keepends=True)
    assert len(lines) > 20
    rc, _, err = _main(capsys, "run", config, "--out", tmp_path / "again", *SHORT)
    assert rc == 0, err  # the intact config re-runs
    for k in range(len(lines)):
        config.write_text("".join(lines[:k]))
        rc, _, err = _main(capsys, "run", config, "--out", tmp_path / "again", *SHORT)
        assert rc == 2, (k, err)
        assert f"{config}: does not match {run / 'summary.json'}" in err
        assert "config.toml: size" in err
    config.write_text(text.replace("t_final = 0.05", "t_final = 0.06"))  # same size, edited
    rc, _, err = _main(capsys, "run", config, "--out", tmp_path / "again", *SHORT)
    assert rc == 2 and "config.toml: sha256" in err and "copy it out of" in err


def test_a_user_model_folder_refuses_a_changed_model_toml(capsys, tmp_path):
    examples = Path(__file__).resolve().parents[1] / "docs" / "examples"
    rc, _, err = _main(capsys, "run", examples / "arm3_wall.toml", "--out", tmp_path, *SHORT)
    assert rc == 0, err
    assert set(smic.verify_output(tmp_path)) == {"model.toml", "config.toml", "trajectory.csv"}
    with open(tmp_path / "model.toml", "a") as fh:
        fh.write("# edited\n")
    rc, _, err = _main(capsys, "run", tmp_path / "config.toml", "--out", tmp_path / "again",
                       *SHORT)
    assert rc == 2 and "model.toml: size" in err and "config.toml" not in err.split("(")[1]


def test_a_failed_rerun_into_a_finished_folder_leaves_no_summary(capsys, tmp_path, monkeypatch):
    old = _finished_run(capsys, tmp_path)
    old_csv = (tmp_path / "trajectory.csv").read_bytes()

    def half_then_die(self, path):  # the writer dies after half of the rows
        def writer(fh):
            fh.write(b"time [s]\n0,1\n")
            raise KeyboardInterrupt

        atomic_write(path, writer)

    monkeypatch.setattr(smic.SimResult, "to_csv", half_then_die)
    rc, _, err = _main(capsys, "run", "model1-wall", "--out", tmp_path, *SHORT,
                       "--set", "sim.t_final=0.04")
    assert rc == 130 and "interrupted" in err
    assert not (tmp_path / "summary.json").exists()  # the old one no longer vouches
    assert (tmp_path / "trajectory.csv").read_bytes() == old_csv  # old or new, never a part
    assert sorted(f.name for f in tmp_path.iterdir()) == ["config.toml", "trajectory.csv"]
    with pytest.raises(smic.OutputError, match="missing"):
        smic.verify_output(tmp_path)
    assert old["files"]["config.toml"] != file_record(tmp_path / "config.toml")  # the new one


_KILL_MIDWAY = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from smic import cli
    savetxt = np.savetxt
    def savetxt_then_die(fname, X, **kw):  # half of the rows reach the file, then SIGKILL
        fh = open(fname, "w") if isinstance(fname, (str, os.PathLike)) else fname
        savetxt(fh, X[: len(X) // 2], **kw)
        fh.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    np.savetxt = savetxt_then_die
    cli.main(sys.argv[1:])
""")


@POSIX
def test_sigkill_while_writing_never_leaves_an_inconsistent_folder(capsys, tmp_path):
    _finished_run(capsys, tmp_path)
    proc = subprocess.run([sys.executable, "-c", _KILL_MIDWAY, "run", "model1-wall", "--out",
                           str(tmp_path), *SHORT, "--set", "sim.dt=2e-4"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    # either the old complete folder or one without summary.json: here the latter
    assert not (tmp_path / "summary.json").exists()
    np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)  # the old, whole file
    leftovers = [f.name for f in tmp_path.iterdir() if f.name.startswith(".")]
    assert leftovers and all(".tmp" in f for f in leftovers)  # the killed writer's temporary
    _finished_run(capsys, tmp_path)  # the next run clears it and vouches for the folder
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]
    smic.verify_output(tmp_path)


# -- Ctrl-C -----------------------------------------------------------------------------------
_LONG_RUN = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    import smic
    mode, out = sys.argv[1], sys.argv[2]
    # 8e7 RK4 steps (half a minute): only Ctrl-C ends it early
    cfg = smic.scenario("model1-wall").replace(
        {"sim.dt": 1e-6, "sim.t_final": 80.0, "sim.record_every": 1000})
    print("running", flush=True)
    try:
        r = smic.simulate(cfg, **({} if mode == "raise" else {"on_interrupt": mode}))
        how = "returned"
    except KeyboardInterrupt as exc:
        r, how = exc.result, "raised"
    np.save(out, r.data)
    print(json.dumps({"how": how, "status": r.status, "success": r.success,
                      "message": r.message, "t": r.time.tolist()}), flush=True)
""")


def _interrupt(argv, delay: float, env=None):
    """Start ``argv``, wait for its first line, send SIGINT ``delay`` s later: (process, its
    stdout after the first line, seconds from SIGINT to exit)."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    first = proc.stdout.readline()
    assert first, proc.stderr.read()
    time.sleep(delay)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    return proc, first + out, err, time.perf_counter() - t0


@POSIX
@pytest.mark.parametrize("mode", ["raise", "return"])
def test_ctrl_c_stops_a_long_simulate_with_the_trajectory_so_far(tmp_path, mode):
    proc, out, err, waited = _interrupt(
        [sys.executable, "-c", _LONG_RUN, mode, str(tmp_path / "data.npy")], 1.0)
    print(f"on_interrupt={mode!r}: SIGINT to exit {waited:.3f} s")
    assert proc.returncode == 0, err
    res = json.loads(out.splitlines()[-1])
    assert res["how"] == {"raise": "raised", "return": "returned"}[mode]
    assert res["status"] == "cancelled" and not res["success"]
    assert res["message"].startswith("cancelled (interrupted) after ")
    # 30 s uninterrupted; the 0.2 s of the poll plus the interpreter's exit
    assert waited < 2.0, waited
    t = np.array(res["t"])
    assert 0.1 < t[-1] < 20.0 and np.allclose(np.diff(t), 1e-3)
    # the part kept is the start of the uninterrupted run, bit for bit
    data = np.load(tmp_path / "data.npy")
    assert data.shape[0] == len(t)
    if mode == "return":
        full = smic.simulate(smic.scenario("model1-wall"), {
            "sim.dt": 1e-6, "sim.t_final": round(t[-1], 3), "sim.record_every": 1000})
        np.testing.assert_array_equal(full.data, data)


_SWEEP = """scenario = "model1-wall"
[sim]
dt = 1e-6
record_every = 1000
[sweep]
chunk_size = 1
[sweep.grid]
"sim.t_final" = [0.001, 0.002, 60.0, 60.0]
"""


@POSIX
def test_ctrl_c_in_smic_sweep_writes_the_finished_runs_and_exits_130(tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text(_SWEEP)
    out = tmp_path / "out"
    # the first line of the child: python -u prints nothing before the sweep, so say it
    argv = [sys.executable, "-c", "import sys; from smic import cli; print('go', flush=True); "
            "sys.exit(cli.main(sys.argv[1:]))", "sweep", str(spec), "--out", str(out),
            "--threads", "2", "--no-progress"]
    proc, stdout, err, waited = _interrupt(argv, 4.0)
    print(f"smic sweep: SIGINT to exit {waited:.3f} s")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "interrupted (Ctrl-C): 2 of 4 runs finished; writing them to " in err  # at once
    assert "interrupted (Ctrl-C): 2 of 4 runs finished and written; 2 marked status " in err
    df = smic.sweep.read_parquet(out / "sweep.parquet")
    assert list(df["status"]) == ["ok", "ok", "cancelled", "cancelled"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["n_cancelled"] == 2
    assert set(smic.verify_output(out)) >= {"sweep.parquet", "sweep.csv", "sweep.toml",
                                             "base_config.toml"}
    assert smic.verify_output(out)["sweep.csv"]["rows"] == 4
    # the folder's sweep.toml, cut short, is refused before anything runs
    (out / "sweep.toml").write_text(_SWEEP[:-20])
    rc = cli.main(["sweep", str(out / "sweep.toml"), "--out", str(tmp_path / "again")])
    assert rc == 2 and not (tmp_path / "again").exists()


@POSIX
def test_ctrl_c_in_smic_run_writes_the_run_so_far_and_exits_130(tmp_path):
    argv = [sys.executable, "-c", "import sys; from smic import cli; print('go', flush=True); "
            "sys.exit(cli.main(sys.argv[1:]))", "run", "model1-wall", "--out", str(tmp_path),
            "--set", "sim.dt=1e-6", "--set", "sim.t_final=80", "--set", "sim.record_every=1000"]
    proc, _, err, waited = _interrupt(argv, 3.0)
    print(f"smic run: SIGINT to exit {waited:.3f} s")
    assert proc.returncode == 130, err
    assert "smic run: interrupted (Ctrl-C); " in err and "Traceback" not in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "cancelled" and not summary["success"]
    assert smic.verify_output(tmp_path)["trajectory.csv"]["rows"] > 100
