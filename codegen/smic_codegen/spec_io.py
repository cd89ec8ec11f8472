"""Reading and writing model descriptions: nested dicts, TOML text, flattening to plain data.

:func:`read_table` builds a part (:mod:`smic_codegen.spec_parts`) from a dict and checks its keys
(unknown keys get a "did you mean"); :func:`model_fields_from_dict` reads a whole description,
:func:`read_toml` its TOML text, :func:`read_arm` expands a URDF arm (through
:func:`smic_codegen.urdf.load_urdf`, which returns plain dicts) into joints and bodies.
:func:`to_plain` and :func:`dict_to_toml` write the other way.  No CasADi.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path

from .errors import SpecError, fail, suggest
from .spec_parts import (ArmSpec, BodySpec, ContactSurfaceSpec, DiffDriveBase, EndEffectorSpec,
                         FlexibleSpec, JointLimits, JointSpec, MimicSpec, Parameter, SpringSpec,
                         SuspensionSpec, Table, TaskRowSpec)
from .urdf import import_urdf, package_file

__all__ = ["read_table", "read_list", "TOP_LEVEL_READERS", "model_fields_from_dict", "read_toml",
           "read_arm", "to_plain", "toml_loads", "toml_string", "dict_to_toml", "MAX_NESTING",
           "too_deep"]

#: levels of nested tables and arrays a description (or a config) may have; the deepest real
#: ones have 4 (``arms[0].parameters.<link>[0]``, a 3x3 ``bodies[0].inertia``), and the readers
#: and checks recurse
MAX_NESTING = 32


def too_deep(data, limit: int = MAX_NESTING) -> bool:
    """Whether ``data`` (dicts, lists and tuples) nests deeper than ``limit`` levels (iterative:
    the structure may be deeper than the recursion limit)."""
    stack = [(data, 0)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, dict):
            v = list(v.values())
        elif not isinstance(v, (list, tuple)):
            continue
        if depth >= limit:
            return True
        stack.extend((x, depth + 1) for x in v)
    return False


def _fields(cls) -> list:
    return [f for f in dataclasses.fields(cls) if f.name != "base_dir"]


def _required(cls) -> list:
    return [f.name for f in _fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]


def read_table(cls, d, path: str, nested=None, **extra):
    """Build ``cls`` from a dict: unknown keys and missing required keys raise SpecError."""
    if not isinstance(d, dict):
        fail(path, d, f"expected a table (dict) with keys {', '.join(f.name for f in _fields(cls))}")
    names = [f.name for f in _fields(cls)]
    for k in d:
        if k not in names:
            raise SpecError(f"{path}.{k}: unknown key{suggest(k, names)}; "
                            f"allowed: {', '.join(names)}")
    for k in _required(cls):
        if k not in d:
            raise SpecError(f"{path}.{k}: missing (required keys of {path}: "
                            f"{', '.join(_required(cls))})")
    kw = dict(d)
    for k, reader in (nested or {}).items():
        if k in kw and kw[k] is not None:
            kw[k] = reader(kw[k], f"{path}.{k}")
    return cls(**kw, **extra)


def _table_list(v, path: str):
    if isinstance(v, dict) or not isinstance(v, (list, tuple)):
        fail(path, v, "expected an array of tables ([[...]] in TOML, a list of dicts)")
    return v


def read_list(cls, v, path: str, **kw):
    return tuple(read_table(cls, x, f"{path}[{i}]", **kw) for i, x in enumerate(
        _table_list(v, path)))


def read_joint(d, path):
    """A ``[[joints]]`` table, with its ``mimic`` and ``limits`` sub-tables."""
    return read_table(JointSpec, d, path, nested={
        "mimic": lambda v, p: read_table(MimicSpec, v, p),
        "limits": lambda v, p: read_table(JointLimits, v, p)})


def _flexible_from(d, path):
    return read_table(FlexibleSpec, d, path, nested={
        "springs": lambda v, p: read_list(SpringSpec, v, p),
        "suspension": lambda v, p: read_table(SuspensionSpec, v, p)})


#: readers of the top-level tables of a description: key -> reader(value, path, base_dir)
TOP_LEVEL_READERS = {
    "parameters": lambda v, p, b: read_list(Parameter, v, p),
    "joints": lambda v, p, b: tuple(read_joint(x, f"{p}[{i}]") for i, x in enumerate(
        _table_list(v, p))),
    "bodies": lambda v, p, b: read_list(BodySpec, v, p),
    "flexible": lambda v, p, b: _flexible_from(v, p),
    "base": lambda v, p, b: read_table(DiffDriveBase, v, p),
    "arms": lambda v, p, b: read_list(ArmSpec, v, p, base_dir=b),
    "end_effector": lambda v, p, b: read_table(EndEffectorSpec, v, p),
    "task": lambda v, p, b: read_list(TaskRowSpec, v, p),
    "contact_surfaces": lambda v, p, b: read_list(ContactSurfaceSpec, v, p),
}


def model_fields_from_dict(d, names, *, base_dir=None) -> dict:
    """The keyword arguments of a ``ModelSpec`` from its nested dict (the TOML structure).

    Parameters
    ----------
    d : dict
        Keys as in ``docs/model-description.md``.
    names : sequence of str
        The ``ModelSpec`` field names (the allowed keys).
    base_dir : str or os.PathLike, optional
        Directory relative ``arms[].urdf`` paths are resolved against (default: cwd).

    Raises
    ------
    SpecError
        Not a dict, an unknown or missing key, or a bad table (the message names the path).
    """
    if not isinstance(d, dict):
        fail("spec", d, "expected a table (dict)")
    if too_deep(d):
        raise SpecError(f"spec: tables and arrays nested more than {MAX_NESTING} levels deep")
    for k in d:
        if k not in names:
            raise SpecError(f"{k}: unknown key{suggest(k, names)}; allowed: "
                            f"{', '.join(names)}")
    if "name" not in d:
        raise SpecError("name: missing (the model name, [a-z][a-z0-9_]*)")
    kw = dict(d)
    bd = None if base_dir is None else os.fspath(base_dir)
    for k, reader in TOP_LEVEL_READERS.items():
        if k in kw and kw[k] is not None:
            kw[k] = reader(kw[k], k, bd)
    return kw


def read_toml(source, base_dir=None) -> tuple[dict, object]:
    """The nested dict of a TOML description and the directory its URDF paths are relative to.

    Parameters
    ----------
    source : str or os.PathLike
        A path (``Path``, or a string without newline and ``=``) or the TOML text.
    base_dir : str or os.PathLike, optional
        Default: the file's directory (text: None, i.e. the working directory).
    """
    loads = toml_loads()
    where = "TOML text"
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source
                                           and "=" not in source):
        path = Path(source)
        where = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise SpecError(f"model description {str(path)!r}: cannot read "
                            f"({exc.strerror or exc})") from None
        except (UnicodeDecodeError, ValueError) as exc:  # ValueError: a NUL in the path
            raise SpecError(f"model description {str(path)!r}: not UTF-8 text (TOML is UTF-8; "
                            f"{exc})") from None
        if base_dir is None:
            base_dir = path.resolve().parent
    elif isinstance(source, str):
        text = source
    else:
        raise SpecError(f"from_toml: expected a path or TOML text, got {source!r}")
    try:
        data = loads(text)
    except ValueError as exc:  # tomllib.TOMLDecodeError is a ValueError
        raise SpecError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:  # the parser recurses into nested arrays and inline tables
        data = None
    if data is None or too_deep(data):
        raise SpecError(f"{where}: tables and arrays nested more than {MAX_NESTING} levels deep")
    return data, base_dir


def read_arm(arm, path: str) -> tuple[list, list, list, dict]:
    """Expand one URDF arm into ``(path, JointSpec)``, ``(path, BodySpec)`` and
    ``(path, Parameter)`` entries and its link frames.

    The arm's own fields are validated before (:mod:`smic_codegen.validate`); the paths name the
    URDF joint or link (``arms[0] (URDF joint 'j1')``) for the messages of the later checks.
    """
    source = arm.urdf if arm.urdf is not None else arm.urdf_text
    try:
        if arm.package is not None:
            source = package_file(arm.package, arm.urdf)
        imp = import_urdf(source, parent=arm.parent, origin=arm.origin, rpy=arm.rpy,
                          prefix=arm.prefix, base_dir=arm.base_dir, lock=arm.lock.as_dict(),
                          parameters=arm.parameters.as_dict(),
                          balance_inertia=bool(arm.balance_inertia), chain=arm.chain,
                          hold=arm.hold.as_dict())
    except SpecError as exc:
        raise SpecError(f"{path}: {exc}") from None
    except (OSError, ValueError) as exc:
        raise SpecError(f"{path}: cannot import the URDF: {exc}") from None
    joints = [(f"{path} (URDF joint {d.get('name')!r})", read_joint(d, f"{path}.joints[{k}]"))
              for k, d in enumerate(imp.joints)]
    bodies = [(f"{path} (URDF link {d.get('name')!r})",
               read_table(BodySpec, d, f"{path}.bodies[{k}]")) for k, d in enumerate(imp.bodies)]
    params = [(f"{path}.parameters ({d['name']!r})", read_table(Parameter, d, f"{path}.parameters"))
              for d in imp.parameters]
    return joints, bodies, params, imp.frames


def toml_loads():
    """``tomllib.loads`` (``tomli`` on Python 3.10)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise SpecError("reading TOML needs Python >= 3.11 (tomllib) or `pip install tomli`"
                            ) from None
    return tomllib.loads


def to_plain(v):
    """A dataclass (nested) as a JSON-safe dict in field order, None fields left out (and
    empty :class:`~smic_codegen.spec_parts.Table` fields, their default)."""
    if isinstance(v, Table):
        return {k: to_plain(x) for k, x in v}
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        out = {}
        for f in dataclasses.fields(v):
            if f.name == "base_dir":
                continue
            x = getattr(v, f.name)
            if x is None or (isinstance(x, Table) and not x):
                continue
            out[f.name] = to_plain(x)
        return out
    if isinstance(v, (list, tuple)):
        return [to_plain(x) for x in v]
    return v


#: a string without a quote, a backslash or a control character (toml_string escapes those)
_NOTHING_TO_ESCAPE = re.compile(r'[^"\\\x00-\x1f\x7f]*')


def toml_string(v: str) -> str:
    """``v`` as a TOML basic string: quote, backslash and every control character escaped
    (also used by ``smic.config.to_toml``: one writer for both kinds of TOML file)."""
    if _NOTHING_TO_ESCAPE.fullmatch(v):  # most strings: quoted as they are
        return '"' + v + '"'
    out = []
    for ch in v:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")  # pragma: no cover


def _toml_key(k: str) -> str:
    """A bare key if it is one (``A-Za-z0-9_-``), else a quoted one (URDF link names)."""
    return k if k and all(c.isascii() and (c.isalnum() or c in "_-") for c in k) \
        else toml_string(k)


def _is_table_list(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit_table(lines: list, header: str, d: dict, array: bool):
    lines.append("")
    lines.append(f"[[{header}]]" if array else f"[{header}]")
    subs = []
    for k, v in d.items():
        if isinstance(v, dict) or _is_table_list(v):
            subs.append((k, v))
        else:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in subs:
        if isinstance(v, dict):
            _emit_table(lines, f"{header}.{_toml_key(k)}", v, False)
        else:
            for x in v:
                _emit_table(lines, f"{header}.{k}", x, True)


def dict_to_toml(d: dict) -> str:
    lines, subs = [], []
    for k, v in d.items():
        if isinstance(v, dict) or _is_table_list(v):
            subs.append((k, v))
        elif isinstance(v, list) and not v and k in TOP_LEVEL_READERS:
            continue  # an empty array of tables is the default
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in subs:
        if isinstance(v, dict):
            _emit_table(lines, k, v, False)
        else:
            for x in v:
                _emit_table(lines, k, x, True)
    return "\n".join(lines) + "\n"
