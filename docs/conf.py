"""Sphinx configuration of the smic reference site (``sphinx-build -W -b html docs DIR``).

The configuration and CLI pages are generated here from the code (smic.config.reference and
smic.cli.build_parser) into ``docs/reference/generated/`` (not committed) at every build.
"""

from __future__ import annotations

from pathlib import Path

import smic
from smic.cli import build_parser
from smic.config.reference import config_reference

project = "smic"
author = "smic contributors"
release = version = smic.__version__
extensions = ["sphinx.ext.autodoc", "numpydoc", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "examples"]
myst_heading_anchors = 3
numpydoc_show_class_members = False
numpydoc_validation_checks: set = set()
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True}
html_theme = "alabaster"
suppress_warnings = ["myst.header"]  # pages start at level 2 under their own titles

_GENERATED = Path(__file__).parent / "reference" / "generated"


def _cell(v) -> str:
    text = "" if v is None else str(v).replace("|", "\\|").replace("\n", " ")
    return text


def _config_page() -> str:
    model = smic.list_models()[0]  # decides only the shapes; see the note below
    lines = ["# Configuration reference", "",
             "Every field of a config, generated from the checkers that validate it "
             "(`smic.config.reference.config_reference`): the default a config gets when it "
             "does not give the field, the unit, the bounds or choices the checker enforces, "
             "and the meaning from the section's docstring. A number for a vector is every "
             "entry, for a matrix that number times the identity. `<i>` is a task row's "
             "index. The plant parameters (`plant.<name>`) are the model's: "
             "`smic.get_model(name).parameters`, units in `parameter_units`, listed for the "
             "built-ins in [the models page](../../models.md).", "",
             "Top-level keys: `model`, `name`, `figures`, `criteria` (the config) and "
             "`scenario`, `gains`, `model_file` (the document: a base scenario, its gain set, a "
             "user model's description).", ""]
    section = None
    for r in config_reference(model):
        top = r.path.split(".")[0]
        if top != section:
            section = top
            lines += ["", f"## `[{top}]`", "", "| field | type | default | unit | allowed | meaning |",
                      "|---|---|---|---|---|---|"]
        lines.append(f"| `{r.path}` | {_cell(r.type)} | `{_cell(r.default)}` | {_cell(r.unit)} "
                     f"| {_cell(r.allowed)} | {_cell(r.meaning)} |")
    return "\n".join(lines) + "\n"


def _cli_page() -> str:
    ap = build_parser()
    lines = ["# Command line reference", "",
             "Generated from `smic.cli.build_parser()`. Exit status: 0 ok, 1 a HARD criterion "
             "not met (`smic run --strict`, `smic reproduce`), 2 a usage, config or run error "
             "(`smic: error: ...` on one line).", "", "```text", ap.format_help().rstrip(), "```"]
    sub = next(a for a in ap._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, parser in sub.choices.items():
        lines += ["", f"## `smic {name}`", "", "```text", parser.format_help().rstrip(), "```"]
    return "\n".join(lines) + "\n"


def _generate(app) -> None:
    _GENERATED.mkdir(parents=True, exist_ok=True)
    for name, text in (("config.md", _config_page()), ("cli.md", _cli_page())):
        f = _GENERATED / name
        if not f.exists() or f.read_text() != text:  # unchanged: no rebuild of the page
            f.write_text(text)


def setup(app):
    app.connect("builder-inited", _generate)
