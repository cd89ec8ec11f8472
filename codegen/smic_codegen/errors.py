"""The error of a bad model description and the helpers that word its messages.

Every bad value of a description raises :class:`SpecError` (a ``ValueError``) naming the dotted
field (``joints[2].axis``), the value and what is allowed; :func:`fail` writes that form and
:func:`suggest` adds the nearest allowed name.
"""

from __future__ import annotations

import difflib

__all__ = ["SpecError", "fail", "suggest"]


class SpecError(ValueError):
    """A model description that is not valid; the message names the field, value and rule."""


def suggest(name, options) -> str:
    """``" (did you mean 'x'?)"`` for the option nearest to ``name``, or ``""``."""
    # cutoff 0.5: short names (L3 vs L2) still get a suggestion
    close = difflib.get_close_matches(str(name), [str(o) for o in options], n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def fail(path: str, value, rule: str):
    """Raise ``SpecError("<path> = <value!r>: <rule>")``."""
    raise SpecError(f"{path} = {value!r}: {rule}")
