"""smic_codegen.cstrings: every string written into generated C stays data.

* examples: a comment cannot close, nest, splice or hold a trigraph; a literal round-trips;
  an identifier is checked with fullmatch (``"tiny\\n"`` is refused, also as a model name);
* fuzz (hypothesis, derandomized, a bounded number of examples): random unicode through
  :func:`c_comment` and :func:`c_string_literal`, many strings in ONE C file per example,
  compiled with ``-std=c99 -pedantic -Wall -Wextra -Werror``: every literal reads back to the
  text's UTF-8 bytes and every statement between the comments survives; random names through
  :func:`c_identifier` come back unchanged or raise :class:`CTextError` naming the value.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest
from codegen_helpers import MODEL1_TOML
from smic_codegen.cstrings import (CTextError, c_comment, c_identifier, c_string_literal,
                                   hash_comment)
from smic_codegen.spec import ModelSpec, SpecError

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

N = int(os.environ.get("SMIC_FUZZ_EXAMPLES", "0")) or None
# as tests/test_fuzz.py: a fixed set of examples in CI, random ones in long local runs
SETTINGS = dict(deadline=None, database=None, derandomize=N is None,
                suppress_health_check=[HealthCheck.too_slow])
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
CC = shutil.which("gcc") or shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")


def _c_program(texts) -> str:
    """A C file: text i as a comment around statement i and as literal i; main prints the
    statements' count and every literal's bytes in hex."""
    lines = ["#include <stdio.h>", "static int count;", "static const char* const lits[] = {"]
    lines += [f"  {c_string_literal(t)}," for t in texts] + ["  0};", "int main(void) {",
                                                               "  int i; const char* p;"]
    for t in texts:
        lines.append(f"  /* {c_comment(t)} */ ++count; /* {c_comment(t)} */")
    lines += ['  printf("%d\\n", count);',
              '  for (i = 0; lits[i]; ++i) { for (p = lits[i]; *p; ++p) '
              'printf("%02x", (unsigned char)*p); printf("\\n"); }', "  return 0;", "}", ""]
    return "\n".join(lines)


def _compile_and_run(texts, tmp_path):
    src, exe = tmp_path / "t.c", tmp_path / "t"
    src.write_text(_c_program(texts))
    build = subprocess.run([CC, *STRICT, str(src), "-o", str(exe)], capture_output=True,
                           text=True)
    assert build.returncode == 0, build.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    lines = out.split("\n")
    assert int(lines[0]) == len(texts)  # no comment swallowed a statement
    # a literal is a C string: it reads back up to its first NUL byte
    assert lines[1:1 + len(texts)] == [t.encode("utf-8", "surrogatepass").split(b"\0")[0].hex()
                                       for t in texts]


EXAMPLES = ["x */ __asm__(\"nop\") /*", "m??/", "??=??(??)??'??<??!??>??-", "ends \\",
            "a\nb\rc\x01\x1b\x7f", "/*/", "*/*/", "N·m, °, Ω, \u202e, 😀", "\ud800", "",
            "\\\\", "?" * 7, "tab\there", "\"quoted\" 'single'", "x" * 250]


def test_comment_examples():
    for t in EXAMPLES:
        c = c_comment(t)
        assert "*/" not in c and "/*" not in c and "??" not in c and not c.endswith("\\")
        assert all(" " <= ch <= "~" for ch in c), c
    assert c_comment("plain text, a/b*c") == "plain text, a/b*c"      # readable as is
    assert c_comment("x */ y /* z") == "x * / y / * z"
    assert c_comment("m??/") == "m?\\?/" and c_comment("N·m\n") == "N\\u00b7m\\u000a"
    assert c_comment("C:\\dir\\") == "C:\\dir\\u005c"
    assert hash_comment("a\nall:\n\trm -rf x") == "a\\u000aall:\\u000a\\u0009rm -rf x"


def test_literal_and_identifier_examples():
    assert c_string_literal("theta1") == '"theta1"'
    assert c_string_literal('a"b\\c??/') == '"a\\042b\\134c\\077\\077/"'
    assert c_string_literal("") == '""'
    assert c_string_literal("x" * 150, width=100).count("\n") == 1
    with pytest.raises(CTextError, match=r"doc = 'xxx.*: 5000 bytes in UTF-8; .* at most 4095"):
        c_string_literal("x" * 5000, field="doc", max_bytes=4095)
    assert c_identifier("smic_1") == "smic_1"
    for bad in ("tiny\n", "my-arm", "1x", "", "a b", "é", None):
        with pytest.raises(CTextError, match=re.escape(f"export name = {bad!r}: must be a C "
                                                       "identifier")):
            c_identifier(bad, "export name")


@needs_cc
def test_examples_compile_strictly(tmp_path):
    _compile_and_run(EXAMPLES, tmp_path)


@pytest.mark.parametrize("field, value", [("name", "tiny\n"), ("parameters.0.name", "m_v\n"),
                                          ("joints.0.name", "x\n")])
def test_names_with_a_trailing_newline_are_refused(field, value):
    d = ModelSpec.from_toml(MODEL1_TOML).to_dict()
    *keys, last = field.split(".")
    cur = d
    for k in keys:
        cur = cur[int(k)] if isinstance(cur, list) else cur[k]
    cur[last] = value
    path = re.sub(r"\.(\d+)", r"[\1]", field)
    with pytest.raises(SpecError, match=re.escape(f"{path} = {value!r}")):
        ModelSpec.from_dict(d)


@needs_cc
@settings(max_examples=N or 30, **SETTINGS)
@given(st.lists(st.text(max_size=60), min_size=1, max_size=40))
def test_fuzz_comments_and_literals_compile_and_round_trip(tmp_path_factory, texts):
    _compile_and_run(texts, tmp_path_factory.mktemp("fuzz"))


@pytest.mark.skipif(shutil.which("make") is None, reason="no make")
@settings(max_examples=N or 20, **SETTINGS)
@given(st.lists(st.text(max_size=60), min_size=1, max_size=40))
def test_fuzz_makefile_comments_stay_comments(tmp_path_factory, texts):
    # each text one "# ..." line (as the export's banner): no rule, command or continuation
    mk = tmp_path_factory.mktemp("make") / "Makefile"
    mk.write_text("".join(f"# {hash_comment(t)}\n" for t in texts) + "all:\n\t@echo ok\n")
    run = subprocess.run(["make", "-s", "-f", str(mk)], capture_output=True, text=True)
    assert (run.returncode, run.stdout, run.stderr) == (0, "ok\n", "")


@settings(max_examples=N or 300, **SETTINGS)
@given(st.one_of(st.text(max_size=20), st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,8}\n?",
                                                     fullmatch=True)))
def test_fuzz_identifiers(name):
    try:
        assert c_identifier(name, "name") == name
    except CTextError as e:
        # the value, shortened past 80 characters of its repr, then the rule
        msg = str(e)
        assert msg.startswith(f"name = {repr(name)[:40]}") and "must be a C identifier" in msg
    else:
        assert re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) and "\n" not in name
