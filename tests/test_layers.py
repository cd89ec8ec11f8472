"""The import layers of ``[tool.importlinter]`` in pyproject.toml hold, and there is no import
cycle inside ``smic`` or ``smic_codegen`` (import-linter, on the installed packages)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint(config: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("lint-imports")  # the console script of import-linter
    return subprocess.run([str(exe), str(config)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)


def test_import_contracts_are_kept():
    pytest.importorskip("importlinter")
    out = _lint(ROOT / "pyproject.toml")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "0 broken" in out.stdout


def test_a_layer_violation_is_reported(tmp_path):
    """The contract can fail: the library's models layer may not import its simulate layer."""
    pytest.importorskip("importlinter")
    cfg = tmp_path / "contracts.toml"
    cfg.write_text('[tool.importlinter]\nroot_packages = ["smic"]\n\n'
                   '[[tool.importlinter.contracts]]\nname = "inverted"\ntype = "layers"\n'
                   'layers = ["smic.models", "smic.simulate"]\n'
                   'ignore_imports = ["smic.** -> smic"]\n')
    out = _lint(cfg)
    assert out.returncode != 0 and "smic.simulate is not allowed to import smic.models" in out.stdout
