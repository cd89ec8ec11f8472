"""Every string that reaches generated or exported C (and the Makefile / CMake around it).

A name, doc or unit is data: written into C it must stay data, whatever it holds.  The three
forms C text takes, one function each, and nothing else writes user text into generated code:

* :func:`c_comment` — text for the inside of a ``/* ... */`` comment: it cannot end the comment,
  open a nested one, splice a line (``\\`` at the end, the trigraph ``??/``) or carry a control
  or non-ASCII character (written as a universal character name, ``\\u00b7``: readable, inert);
* :func:`c_string_literal` — a C99 string literal that reads back to the text's UTF-8 bytes;
* :func:`c_identifier` — a name that must be an identifier as given, checked with
  ``re.fullmatch`` (``re.match`` with ``$`` accepts a trailing newline), else a clear error;
* :func:`hash_comment` — one line of a ``#`` comment of a Makefile or CMakeLists.txt.

Bottom layer of smic_codegen: no CasADi, no other module of the package.
"""

from __future__ import annotations

import re

__all__ = ["C_IDENTIFIER", "CTextError", "c_comment", "c_identifier", "c_string_literal",
           "hash_comment", "identifier_like"]

#: a C (and Python) identifier; use with ``fullmatch`` only
C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: the longest string literal every C99 compiler must accept (5.2.4.1; -pedantic warns beyond)
C99_MAX_LITERAL = 4095


class CTextError(ValueError):
    """A string that cannot be written into C as asked (an identifier that is not one, a
    literal longer than C99 allows); the message names the field, the value and the rule."""


def _printable(ch: str) -> bool:
    return " " <= ch <= "~"


def _ucn(ch: str) -> str:
    n = ord(ch)
    return f"\\u{n:04x}" if n <= 0xFFFF else f"\\U{n:08x}"


def c_comment(text: str) -> str:
    """``text`` made safe for the inside of a ``/* ... */`` comment, kept on one line.

    Printable ASCII stays as is, except: ``*/`` and ``/*`` get a space (``* /``, ``/ *``), the
    second ``?`` of ``??`` is written ``\\?`` (no trigraph), a final ``\\`` is written
    ``\\u005c`` (no line splice).  Every other character (control, non-ASCII) is written as its
    universal character name ``\\uXXXX`` / ``\\UXXXXXXXX``, which a comment does not interpret.

    Parameters
    ----------
    text : str
        Any text (a name, doc, unit, path, ...).

    Returns
    -------
    str
        The comment text; place it between ``/* `` and `` */`` (with the spaces).
    """
    out = "".join(ch if _printable(ch) else _ucn(ch) for ch in str(text))
    out = re.sub(r"\*(?=/)", "* ", out)
    out = re.sub(r"/(?=\*)", "/ ", out)
    out = re.sub(r"\?(?=\?)", "?\\\\", out)
    if out.endswith("\\"):
        out = out[:-1] + "\\u005c"
    return out


def hash_comment(text: str) -> str:
    """``text`` for one ``#`` comment line of a Makefile or CMakeLists.txt: as :func:`c_comment`
    (one line: no newline can start a rule or a command; no final ``\\``, which continues a
    Makefile comment onto the next line)."""
    return c_comment(text)


def c_string_literal(text: str, width: int = 100, *, field: str = "text",
                     max_bytes: int | None = None) -> str:
    """``text`` (UTF-8) as a C99 string literal, split over lines of ``width`` bytes.

    Printable ASCII stays as is except ``"``, ``\\`` and ``?`` (so no trigraph can form); every
    other byte, control or part of a non-ASCII character, is a 3-digit octal escape, which cannot
    take the next character as one of its digits.  A newline also ends a line of the literal.

    Parameters
    ----------
    text : str
        Any text.
    width : int
        Bytes per line of the literal (adjacent literals concatenate).
    field, max_bytes
        With ``max_bytes`` (e.g. :data:`C99_MAX_LITERAL`), a longer text is refused with a
        :class:`CTextError` naming ``field``.

    Returns
    -------
    str
        ``"..."`` (several adjacent literals, one per line, for a long text).
    """
    data = str(text).encode("utf-8", errors="surrogatepass")
    if max_bytes is not None and len(data) > max_bytes:
        raise CTextError(f"{field} = {_short(text)}: {len(data)} bytes in UTF-8; a string in "
                         f"the generated C may have at most {max_bytes} (C99's limit)")
    out, line = [], []
    for b in data:
        c = chr(b)
        line.append(c if (32 <= b < 127 and c not in '"\\?') else f"\\{b:03o}")
        if b == 10 or len(line) >= width:
            out.append('"' + "".join(line) + '"')
            line = []
    if line:
        out.append('"' + "".join(line) + '"')
    return "\n".join(out) if out else '""'


def identifier_like(name: str) -> str:
    """The nearest C identifier to ``name`` (anything else becomes ``_``), for suggestions."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", str(name))
    return out if C_IDENTIFIER.fullmatch(out) else "_" + out


def c_identifier(name, field: str = "name") -> str:
    """``name`` itself, checked to be a C identifier ``[A-Za-z_][A-Za-z0-9_]*``.

    Raises
    ------
    CTextError
        ``name`` is not a string or not an identifier (e.g. ``"my-arm"``, ``"tiny\\n"``); the
        message names ``field``, the value and a suggestion.
    """
    if not isinstance(name, str) or not C_IDENTIFIER.fullmatch(name):
        hint = f", e.g. {identifier_like(name)!r}" if isinstance(name, str) else ""
        raise CTextError(f"{field} = {_short(name)}: must be a C identifier "
                         f"([A-Za-z_][A-Za-z0-9_]*){hint}")
    return name


def _short(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + f"... ({len(str(value))} characters)"
