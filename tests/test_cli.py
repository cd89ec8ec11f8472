"""The command line as a newcomer meets it: versions, usage errors (exit 2, ``smic: error:``, one
line), one-line warnings, the wrong kind of file named, did-you-mean for the top-level keys, the
sweep extras, the cache, and the provenance of ``summary.json``.

Cost: about 3 s (short runs without figures; one user model compiled once into the cache).
"""

from __future__ import annotations

import csv
import json
import sys
import warnings
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import cli

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
#: a short run: no contact yet, a few hundred steps
SHORT = ["--no-figures", "--set", "sim.t_final=0.05"]


def _main(capsys, *argv):
    """``smic ARGV`` in this process: (exit status, stdout, stderr lines)."""
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:  # argparse: --version, --help and its usage errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, [line for line in err.splitlines() if line]


def test_version(capsys):
    rc, out, _ = _main(capsys, "--version")
    assert rc == 0 and out.strip() == f"smic {smic.__version__}"


@pytest.mark.parametrize("argv", [
    ["run", "model1-wall"],                               # argparse: --out missing
    ["nosuch"],                                           # argparse: unknown subcommand
    ["run", "model1-wall", "--out", "x", "--set", "plant.k"],  # --set without '='
])
def test_usage_errors_exit_2_with_the_prefix(capsys, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _main(capsys, *argv)
    assert rc == 2
    assert [line for line in err if line.startswith("smic: error: ")], err


def test_out_at_an_existing_file_is_one_line(capsys, tmp_path):
    target = tmp_path / "results"
    target.write_text("not a directory")
    rc, _, err = _main(capsys, "run", "model1-wall", "--out", str(target), *SHORT)
    assert rc == 2
    assert err == [f"smic: error: --out {target}: is an existing file, not a directory; give a "
                   "directory (it is created if missing)"]


def test_out_at_an_uncreatable_path_is_one_line(capsys, tmp_path):
    (tmp_path / "file").write_text("")
    target = tmp_path / "file" / "sub"  # a file is in the way: no user can create this
    rc, _, err = _main(capsys, "run", "model1-wall", "--out", str(target), *SHORT)
    assert rc == 2 and len(err) == 1
    assert err[0].startswith(f"smic: error: --out {target}: cannot create the directory")


def test_a_warning_is_one_line_without_source(capsys, tmp_path):
    # a step at 75 % of the rk4 limit: smic.stability warns before the run
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        rc, _, err = _main(capsys, "run", "model1-wall", "--out", str(tmp_path), "--no-figures",
                           "--set", "sim.dt=0.05", "--set", "sim.t_final=0.5",
                           "--set", "sim.record_every=1")
    assert rc == 0
    assert err and all(line.startswith("smic: warning: StabilityWarning: sim.dt = 0.05 s")
                       for line in err), err
    assert len(err) == 1 and ".py" not in err[0]


def test_a_model_description_given_to_run_is_named(capsys, tmp_path):
    desc = EXAMPLES / "arm3_on_flexible_base.toml"
    rc, _, err = _main(capsys, "run", str(desc), "--out", str(tmp_path))
    assert rc == 2 and len(err) == 1
    assert "this is a model description" in err[0] and f"smic compile {desc}" in err[0]
    assert 'model_file = "arm3_on_flexible_base.toml"' in err[0]


def test_a_config_given_to_compile_is_named(capsys):
    rc, _, err = _main(capsys, "compile", str(EXAMPLES / "arm3_wall.toml"))
    assert rc == 2 and len(err) == 1
    assert "this is a run config (model_file" in err[0] and "smic run" in err[0]


def test_a_broken_description_keeps_its_own_message(capsys, tmp_path):
    # the "wrong kind" message must not swallow the description's own errors
    bad = tmp_path / "robot.toml"
    bad.write_text("bodys = []\n" + (EXAMPLES / "arm3_on_flexible_base.toml").read_text())
    rc, _, err = _main(capsys, "compile", str(bad))
    assert rc == 2 and "bodys: unknown key (did you mean 'bodies'?)" in err[0]


def test_every_top_level_key_is_in_the_did_you_mean_list(capsys, tmp_path):
    from smic.config import DOCUMENT_KEYS, TOP_LEVEL

    for key in (*DOCUMENT_KEYS, *TOP_LEVEL):
        typo = key[:-2] + key[-1]  # one letter dropped: "scenaro", "gais", ...
        f = tmp_path / f"{key}.toml"
        f.write_text(f'scenario = "model1-wall"\n{typo} = "x"\n')
        rc, _, err = _main(capsys, "run", str(f), "--out", str(tmp_path / "out"))
        assert rc == 2 and f"did you mean {key!r}?" in err[0], (key, err)


def test_sweep_without_the_extras_says_what_to_install(capsys, tmp_path, monkeypatch):
    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text('scenario = "model1-wall"\n[sim]\nt_final = 0.02\n'
                          '[sweep.grid]\n"controller.phi" = [0.01, 0.05]\n')
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now fails
    rc, _, err = _main(capsys, "sweep", str(sweep_file), "--out", str(tmp_path / "out"),
                       "--no-progress")
    assert rc == 2 and len(err) == 1
    assert "module 'pandas' is not installed" in err[0] and "pip install 'smic[sweep]'" in err[0]


def test_cache_clear_of_an_unknown_model_names_the_cached_ones(capsys):
    m = smic.compile_model(EXAMPLES / "arm3_on_flexible_base.toml")  # one cached model at least
    rc, _, err = _main(capsys, "cache", "clear", "--model", "nosuch")
    assert rc == 2 and len(err) == 1
    assert "no build of that model" in err[0] and m.name in err[0].split("cached models: ")[1]
    assert m.library and Path(m.library).exists()  # nothing was removed


def test_summary_json_provenance(capsys, tmp_path):
    rc, _, _ = _main(capsys, "run", "model1-wall", "--out", str(tmp_path), *SHORT,
                     "--set", "sim.dt=1e-4", "--set", "sim.record_every=7")
    assert rc == 0
    prov = json.loads((tmp_path / "summary.json").read_text())["provenance"]
    with open(tmp_path / "trajectory.csv") as fh:
        t = np.array([float(row[0]) for row in list(csv.reader(fh))[1:]])
    # the names say which interval is which, and the recorded samples agree
    assert prov["step_s"] == 1e-4 and prov["record_every"] == 7
    np.testing.assert_allclose(np.diff(t), prov["sample_interval_s"], rtol=1e-6)
    assert prov["smic_version"] == smic.__version__
    assert prov["numpy_version"] == np.__version__
    assert prov["casadi_version"] == metadata.version("casadi")  # built with the installed one
    assert prov["model_hash"] == smic.get_model("model1").content_hash
    for key in ("core_compiler", "core_flags", "model_compiler", "model_flags"):
        assert prov[key].strip(), key
    assert "-fno-math-errno" in prov["model_flags"]  # the generated C's own flags are named


def test_user_model_provenance_is_its_cache_entry(tmp_path):
    m = smic.compile_model(EXAMPLES / "arm3_on_flexible_base.toml")
    cfg = smic.load_config(EXAMPLES / "arm3_wall.toml")
    build = json.loads((Path(m.library).parent / "build.json").read_text())
    prov = smic.result.provenance(m, cfg)
    assert prov["model_hash"] == m.content_hash == build["content_hash"]
    assert prov["model_flags"].split() == build["command"][1:]


def test_every_subcommand_help_describes_it(capsys):
    """``smic <command> --help`` says what the command does (not only its usage line)."""
    for action in cli.build_parser()._subparsers._group_actions:
        for name, parser in action.choices.items():
            assert parser.description, f"smic {name} --help has no description"
    rc, out, _ = _main(capsys, "cache", "--help")
    assert rc == 0 and "per-user cache" in out and "list: the builds" in out


def test_a_failed_run_says_why_nothing_else_was_written(capsys, tmp_path):
    rc, _, err = _main(capsys, "run", "model1-wall", "--out", str(tmp_path / "r"),
                       "--set", "sim.dt=0.2", "--set", "sim.t_final=2.0")
    assert rc == 2
    assert any("the run failed" in line and "no metrics, criteria or figures" in line
               for line in err), err
