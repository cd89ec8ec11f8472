"""The repository stands alone: nothing points outside a clone, and every method citation resolves.

``docs/method.md`` is the method reference of the project. Code, tests and documents cite it by
section (``§2.7``), assumption (``[A-1.3]``), departure (``[D-2]``), erratum (``E-6``),
verification property (``V-14``) and acceptance criterion (``C1-7a``, ``M2-9b``). These tests scan
every tracked file and fail on

* a path to a document that exists only next to the developers' checkout (the project's
  specification once lived outside the repository), and
* a citation that ``docs/method.md`` does not define, so that a citation cannot dangle.

Each check is a function of plain text, exercised on a bogus citation or path below, so a scanner
that finds nothing cannot pass for a clean repository.
"""

from __future__ import annotations

import re
import subprocess
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
METHOD = ROOT / "docs" / "method.md"
THIS_FILE = Path(__file__).resolve()  # holds the forbidden paths and bogus citations: not scanned

#: Substrings that point outside a clone of the repository.
OUTSIDE_REFERENCES = ("../shared", "/work/shared", "shared/spec", "model-spec.md")

#: Directories a source walk skips when git is not available (build trees, environments, caches).
_SKIP_DIRS = {".git", ".venv", "build", "_skbuild", "__pycache__", ".pytest_cache", ".hypothesis",
              "results"}

#: Citation kinds: name -> pattern of a citation; group 1 is the id it must resolve to.
#: A criterion cited in parts carries a letter (C1-7a, M2-9b, C1-3s); it resolves to its row.
CITATIONS = {
    "section": re.compile(r"§ ?(\d+(?:\.\d+)?)"),
    "assumption": re.compile(r"\b(A-\d+\.\d+)\b"),
    "departure": re.compile(r"\b(D-\d+)\b"),
    "erratum": re.compile(r"\b(E-\d+b?)\b"),
    "verification": re.compile(r"\b(V-\d+)\b"),
    "criterion": re.compile(r"\b((?:C1|C2|M2)-\d+)[a-z]?\b"),
}

#: Where docs/method.md defines an id: a heading "## §2.7 ...", the first cell of a table row
#: ("| C1-7 HARD | ...", "| D-2 | ..."), or the bold start of a list item ("* **V-14 ...**").
_SECTION_HEADING = re.compile(r"^#{2,4} §(\d+(?:\.\d+)?) ", re.M)
_TABLE_ID = re.compile(r"^\| ((?:[ADEV]|C1|C2|M2)-\d+(?:\.\d+)?b?)\b", re.M)
_LIST_ID = re.compile(r"^\* \*\*((?:[ADEV]|C1|C2|M2)-\d+(?:\.\d+)?)\b", re.M)


def tracked_files() -> list[Path]:
    """Text files of the repository: ``git ls-files``, or a walk of the tree without git.

    Returns
    -------
    list of Path
        Absolute paths of the files that exist and decode as UTF-8 without NUL bytes.
    """
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], check=True,
                             capture_output=True, text=True).stdout
        paths = [ROOT / name for name in out.split("\0") if name]
    except (OSError, subprocess.CalledProcessError):  # an unpacked sdist: no git metadata
        paths = [p for p in ROOT.rglob("*")
                 if p.is_file() and not _SKIP_DIRS.intersection(p.relative_to(ROOT).parts)]
    texts = []
    for path in paths:
        try:
            text = path.read_text(encoding="utf-8")
        except (FileNotFoundError, UnicodeDecodeError):  # deleted in the work tree, or binary
            continue
        if "\0" not in text:
            texts.append(path)
    return texts


def outside_references(text: str) -> list[str]:
    """The substrings of :data:`OUTSIDE_REFERENCES` that occur in ``text``, in that order."""
    return [ref for ref in OUTSIDE_REFERENCES if ref in text]


def citations(text: str) -> dict[str, set[str]]:
    """Ids cited in ``text``, per kind of :data:`CITATIONS` (an empty set if none)."""
    return {kind: set(pattern.findall(text)) for kind, pattern in CITATIONS.items()}


def definitions(method_text: str) -> list[str]:
    """Every id the method reference defines, in order, ``"§2.7"`` style for sections.

    A list, not a set, so that a duplicated definition can be detected.
    """
    return ([f"§{s}" for s in _SECTION_HEADING.findall(method_text)]
            + _TABLE_ID.findall(method_text) + _LIST_ID.findall(method_text))


def dangling(text: str, defined: set[str]) -> list[str]:
    """Citations in ``text`` that ``defined`` (from :func:`definitions`) lacks, sorted."""
    cited = citations(text)
    ids = {f"§{s}" for s in cited.pop("section")}.union(*cited.values())
    return sorted(ids - defined)


def _github_anchor(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation dropped, '-' for ' '."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


@pytest.fixture(scope="module")
def method_text() -> str:
    return METHOD.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def defined(method_text) -> set[str]:
    return set(definitions(method_text))


@pytest.fixture(scope="module")
def files() -> list[Path]:
    found = tracked_files()
    names = {p.relative_to(ROOT).as_posix() for p in found}
    # the scan reaches the places that cite the method (a wrong root would find nothing)
    assert {"README.md", "docs/method.md", "docs/architecture.md"} <= names
    return found


# --- nothing points outside a clone --------------------------------------------------------------


def test_outside_reference_detector_finds_each_pattern():
    assert outside_references("see ../shared/spec/model-spec.md §2.7") == [
        "../shared", "shared/spec", "model-spec.md"]
    assert outside_references("cat /work/shared/paper/x.md") == ["/work/shared"]
    # "model-specific" is not a path to the old document
    assert outside_references("Nothing else is model-specific; see docs/method.md §2.7.") == []


def test_no_tracked_file_points_outside_the_repository(files):
    offenders = {p.relative_to(ROOT).as_posix(): outside_references(p.read_text(encoding="utf-8"))
                 for p in files if p != THIS_FILE}
    offenders = {name: refs for name, refs in offenders.items() if refs}
    assert not offenders, f"files referring to documents outside the repository: {offenders}"


# --- every citation resolves in docs/method.md ---------------------------------------------------


def test_method_reference_defines_every_kind_once(method_text):
    ids = definitions(method_text)
    repeated = sorted(i for i, n in Counter(ids).items() if n > 1)
    assert not repeated, f"defined more than once in docs/method.md: {repeated}"
    # each kind has its definitions (a broken definition pattern would leave a kind empty)
    for probe in ("§2.7", "§3.10", "A-1.1", "A-2.6", "D-1", "D-6", "E-4b", "E-18", "V-1", "V-19",
                  "C1-10", "C2-7", "M2-9"):
        assert probe in ids, probe


def test_dangling_detector_reports_bogus_citations(defined):
    bogus = "see §9.9 and §2.8, [A-3.1], [D-7], E-40, V-99, C1-11, C2-8b and M2-10"
    assert dangling(bogus, defined) == sorted(
        ["§9.9", "§2.8", "A-3.1", "D-7", "E-40", "V-99", "C1-11", "C2-8", "M2-10"])
    # real citations, including sub-parts of criteria, resolve
    good = "spec (8); method §2.7 and §1.2–§1.5, [A-1.3], [D-2], E-6, V-14, C1-7a, C1-3s, M2-9b"
    assert dangling(good, defined) == []
    # the kinds are told apart: 1E-6 is a number, "A-1" (a study id) is not an assumption
    assert citations("tol 1E-6, study A-1")["erratum"] == set()
    assert citations("tol 1E-6, study A-1")["assumption"] == set()


def test_every_citation_in_the_repository_resolves(files, defined):
    found: dict[str, set[str]] = {kind: set() for kind in CITATIONS}
    missing = {}
    for path in (p for p in files if p != THIS_FILE):
        text = path.read_text(encoding="utf-8")
        for kind, ids in citations(text).items():
            found[kind] |= ids
        if bad := dangling(text, defined):
            missing[path.relative_to(ROOT).as_posix()] = bad
    assert not missing, f"citations that docs/method.md does not define: {missing}"
    # the scan saw real citations of every kind (a broken pattern would see none)
    assert {"2.7", "3.10"} <= found["section"]
    assert {"A-1.3", "D-2", "V-14", "E-6", "C1-1", "M2-9"} <= set().union(*found.values())


def test_method_contents_links_resolve(method_text):
    anchors = {_github_anchor(h) for h in re.findall(r"^#{1,4} (.+)$", method_text, re.M)}
    links = re.findall(r"\]\(#([^)]+)\)", method_text)
    assert links, "docs/method.md has a contents line linking its sections"
    assert not sorted(set(links) - anchors), sorted(set(links) - anchors)
    assert _github_anchor("§2.7 Acceptance criteria (model 1)") == "27-acceptance-criteria-model-1"


# --- project metadata agrees with pyproject.toml ---------------------------------------------------


def _cff_scalar(text: str, key: str, indent: str = "") -> str:
    """The value of a top-level (or ``indent``-ed) ``key: value`` line of CITATION.cff, unquoted."""
    match = re.search(rf"^{indent}{key}: *\"?([^\"\n]+)\"?$", text, re.M)
    assert match, f"CITATION.cff has no {key!r}"
    return match.group(1).strip()


def test_citation_file_matches_pyproject_and_method_reference(method_text):
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    version = re.search(r'__version__ = "([^"]+)"',
                        (ROOT / "python" / "smic" / "_version.py").read_text()).group(1)
    assert project["dynamic"] == ["version"]  # the one source is smic/_version.py
    assert _cff_scalar(cff, "version") == version
    assert _cff_scalar(cff, "license") == project["license"]["text"]
    # LICENSE carries the text of the SPDX license that pyproject.toml declares
    license_title = {"BSD-3-Clause": "BSD 3-Clause License"}[project["license"]["text"]]
    assert (ROOT / "LICENSE").read_text(encoding="utf-8").splitlines()[0] == license_title
    # the paper CITATION.cff cites is the one docs/method.md restates (quoted as a block there)
    paper_title = _cff_scalar(cff, "title", indent="    ")
    assert paper_title in " ".join(re.sub(r"^> ?", "", method_text, flags=re.M).split())
    # the helper really reads the file: a key it lacks is an error, not an empty match
    with pytest.raises(AssertionError, match="no 'doi'"):
        _cff_scalar(cff, "doi")
