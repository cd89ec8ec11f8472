"""Every Python and shell block of ``README.md`` and ``docs/**/*.md`` runs as written.

Each Markdown file's blocks run in a fresh directory that holds what a clone ships for them
(``docs/examples/``), paths relative to the clone's root as the README writes them:

* ``python`` blocks of one file run in order as one script in a new interpreter (as a reader
  pastes them into ``tutorial.py``; a block that would need a ``__main__`` guard fails here);
  a block of ``>>>`` prompts is a doctest (its expected output, exceptions included, must match);
* ``bash`` blocks run with ``bash -e``.  They reuse this environment's install: ``python3 -m venv
  DIR`` makes an empty ``DIR/bin/activate`` and ``pip install .`` / ``pip install ".[extra]"``
  checks that the extra exists in ``pyproject.toml`` and is installed here, instead of building
  smic again;
* a block preceded by ``<!-- illustrative: why -->`` is not run (few, each with its reason:
  :data:`MAX_ILLUSTRATIVE`); every other fenced block must name its language, and only
  ``python``, ``bash``, ``toml``, ``text`` and ``xml`` (and MyST directives such as
  ``{toctree}``) are allowed, so no runnable block hides under another name.

Cost: about 40 s (the README's main job with its figures, two 56-run sweeps, a Dask cluster).
"""

from __future__ import annotations

import doctest
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LANGUAGES = {"python", "bash", "toml", "text", "xml"}
RUN = {"python", "bash"}
#: the blocks that may be marked illustrative, over all files
MAX_ILLUSTRATIVE = 3
_FENCE = re.compile(r"^```(\S*)(?:\s.*)?$")  # a MyST directive may take an argument
_MARK = re.compile(r"^<!--\s*illustrative\s*:\s*(\S.*?)\s*-->\s*$")


@dataclass(frozen=True)
class Block:
    path: Path
    line: int           #: 1-based line of the opening fence
    language: str
    code: str
    illustrative: str   #: the reason, "" for a block that runs

    def __str__(self):
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown file, with the ``<!-- illustrative: ... -->`` marks."""
    out, lines = [], path.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        mark = _MARK.match(lines[k]) if k >= 0 else None
        out.append(Block(path, i + 1, m.group(1), "\n".join(lines[i + 1:j]) + "\n",
                         mark.group(1) if mark else ""))
        i = j + 1
    return out


ALL = [b for p in DOCS for b in blocks(p)]
FILES_WITH_CODE = sorted({b.path for b in ALL if b.language in RUN and not b.illustrative})


def test_every_block_names_an_allowed_language():
    # {toctree}, {include}: MyST directives of the reference site, not code
    bad = [f"{b}: ```{b.language}" for b in ALL
           if b.language not in LANGUAGES and not re.fullmatch(r"\{[a-z-]+\}", b.language)]
    assert not bad, "fenced blocks without an allowed language: " + ", ".join(bad)


def test_illustrative_blocks_are_few():
    marked = [b for b in ALL if b.illustrative]
    assert len(marked) <= MAX_ILLUSTRATIVE, [str(b) for b in marked]


def test_the_parser_sees_marks_and_languages(tmp_path):
    # the collector itself: a marked block is skipped, an unmarked one is not
    md = tmp_path / "x.md"
    md.write_text("<!-- illustrative: too long -->\n\n```bash\nsleep 1000\n```\n\n```python\n"
                  "x = 1\n```\n")
    got = blocks(md)
    assert [(b.language, b.illustrative, b.code) for b in got] == [
        ("bash", "too long", "sleep 1000\n"), ("python", "", "x = 1\n")]


# --- the environment the blocks run in ------------------------------------------------------
_PYTHON3 = """#!/bin/sh
# python3 -m venv DIR: reuse the test's environment (an empty DIR/bin/activate)
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then mkdir -p "$3/bin" && : > "$3/bin/activate"; exit 0; fi
exec "{python}" "$@"
"""
_PIP = """#!{python}
# pip install . / ".[extra]": the extra must exist and be installed in this environment
import re, sys, tomllib
from importlib import metadata
args = sys.argv[1:]
if not args or args[0] != "install" or len(args) != 2:
    sys.exit(f"pip shim of the snippet test: only `pip install .` or `pip install \\".[extra]\\"`, got {{args}}")
m = re.fullmatch(r"\\.(?:\\[([a-z_,-]+)\\])?", args[1])
if not m:
    sys.exit(f"pip shim: {{args[1]!r}} is not the project (`.`) with optional extras")
extras = tomllib.load(open("{pyproject}", "rb"))["project"]["optional-dependencies"]
for extra in filter(None, (m.group(1) or "").split(",")):
    if extra not in extras:
        sys.exit(f"pip shim: no extra {{extra!r}} in pyproject.toml (extras: {{', '.join(extras)}})")
    for req in extras[extra]:
        name = re.match(r"[A-Za-z0-9_.-]+", req).group(0)
        try:
            metadata.version(name)
        except metadata.PackageNotFoundError:
            sys.exit(f"pip shim: extra {{extra!r}} needs {{name}}, which this environment lacks")
print(f"(snippet test) {{' '.join(sys.argv)}}: installed in this environment")
"""


@pytest.fixture(scope="module")
def shims(tmp_path_factory) -> Path:
    bin_dir = tmp_path_factory.mktemp("shims")
    for name, text in (("python3", _PYTHON3), ("pip", _PIP)):
        f = bin_dir / name
        f.write_text(text.format(python=sys.executable, pyproject=ROOT / "pyproject.toml"))
        f.chmod(0o755)
    return bin_dir


def _fresh_dir(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "docs" / "examples", tmp_path / "docs" / "examples")
    return tmp_path


def _env(shims: Path) -> dict:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(shims), str(Path(sys.executable).parent), env["PATH"]])
    env["MPLBACKEND"] = "Agg"
    env["PYTHONWARNINGS"] = "error"  # the suite's filterwarnings = error, in the children too
    return env


def _run(cmd, cwd, env, what):
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, (f"{what} failed (exit {p.returncode})\n--- stdout\n"
                               f"{p.stdout[-3000:]}\n--- stderr\n{p.stderr[-3000:]}")
    return p


@pytest.mark.parametrize("path", FILES_WITH_CODE, ids=lambda p: str(p.relative_to(ROOT)))
def test_blocks_run_as_written(path, tmp_path, shims):
    cwd, env = _fresh_dir(tmp_path), _env(shims)
    mine = [b for b in ALL if b.path == path and b.language in RUN and not b.illustrative]
    for b in (b for b in mine if b.language == "bash"):
        _run(["bash", "-e", "-c", b.code], cwd, env, f"bash block {b}")
    script, tests = [], []
    for b in (b for b in mine if b.language == "python"):
        if b.code.lstrip().startswith(">>>"):
            tests.append(b)
        else:  # one script per file; a marker line per block says where a failure is
            script.append(f"# --- {b}\n{b.code}")
    if script:
        (cwd / "snippets.py").write_text("\n".join(script))
        _run([sys.executable, "snippets.py"], cwd, env, f"python blocks of {path.name}")
    for b in tests:
        (cwd / "doctest_block.py").write_text(_DOCTEST.format(text=b.code, name=str(b)))
        _run([sys.executable, "doctest_block.py"], cwd, env, f"doctest {b}")


_DOCTEST = '''
import doctest, sys, warnings
warnings.simplefilter("default")  # as in a session: warnings go to stderr, not into the output
text = {text!r}
flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
test = doctest.DocTestParser().get_doctest(text, {{}}, {name!r}, {name!r}, 0)
runner = doctest.DocTestRunner(optionflags=flags)
runner.run(test)
sys.exit(1 if runner.failures or not test.examples else 0)
'''
