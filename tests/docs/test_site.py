"""The reference site builds with warnings as errors: every page in a toctree of docs/index,
every cross-reference resolved, every autodoc'd docstring parsed, the generated configuration
and CLI pages written.

Cost: about 10 s (one HTML build in a subprocess).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_sphinx_build_without_warnings(tmp_path):
    out = tmp_path / "html"
    p = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        "-d", str(tmp_path / "doctrees"), str(ROOT / "docs"), str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-5000:]
    pages = {f.relative_to(out).as_posix() for f in out.rglob("*.html")}
    for page in ("index.html", "method.html", "reference/api.html",
                 "reference/generated/config.html", "reference/generated/cli.html"):
        assert page in pages, page
    config = (out / "reference" / "generated" / "config.html").read_text()
    assert "sim.dt" in config and "controller.k_s" in config
    assert "smic.simulate" in (out / "reference" / "api.html").read_text()
