"""Atomic output files and the ``summary.json`` that vouches for an output folder.

Every file smic writes goes to a temporary in the same folder, is flushed and ``fsync``-ed and
then ``os.replace``-d onto its name: a reader (or a kill at any moment) sees the old file or the
new one, never a part.  An output folder (``smic run``, ``smic sweep``, ``smic reproduce``) has
its ``summary.json`` removed first and written last, with the size, SHA-256 and (CSV) row count
of each sibling it vouches for, so :func:`verify_output` can tell a complete folder from one a
kill or an edit left behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import tempfile
from pathlib import Path

from .exceptions import OutputError

SUMMARY = "summary.json"
# the temporaries of atomic_path (".NAME.<8 random>.tmp.SUFFIX"): what a kill leaves behind
_TEMPORARY = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp(\.[^.]*)?")

# the process umask, read once at import: os.umask both sets and returns it, so reading it
# later would race with other threads creating files
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX; a no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` (same suffix) to write; on success it is
    ``fsync``-ed and replaces ``path``, on an exception it is removed and ``path`` is untouched.

    For writers that want a file name (e.g. matplotlib's animation writers); see
    :func:`atomic_write` for data and file-object writers.

    Parameters
    ----------
    path : str or Path
        The final file name.

    Yields
    ------
    Path
        The temporary file (it exists, empty, when yielded).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; a plain open() would not
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write(path, data) -> Path:
    """Write ``data`` to ``path`` atomically (temporary in the same folder, ``fsync``,
    ``os.replace``).

    Parameters
    ----------
    path : str or Path
    data : str, bytes or callable
        Text (written as UTF-8), bytes, or ``writer(fh)`` called with the temporary opened in
        binary mode (e.g. ``lambda fh: fig.savefig(fh, format="png")``).

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        if callable(data):
            data(fh)
        else:
            fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        fh.flush()
    return path


def save_figure(fig, path, **kwargs) -> Path:
    """``fig.savefig(path, **kwargs)`` atomically; the format is the suffix of ``path`` unless
    ``format=`` says otherwise (a file object carries no suffix)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or None)
    return atomic_write(path, lambda fh: fig.savefig(fh, **kwargs))


def file_record(path) -> dict:
    """``{"size": bytes, "sha256": hex}`` of a file, and ``"rows"`` (data lines after the
    header) for a ``.csv``: what ``summary.json`` records of each file it vouches for."""
    h = hashlib.sha256()
    size = lines = 0
    last = b"\n"
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
            size += len(chunk)
            lines += chunk.count(b"\n")
            last = chunk[-1:]
    rec = {"size": size, "sha256": h.hexdigest()}
    if Path(path).suffix == ".csv":
        rec["rows"] = max(lines + (last != b"\n") - 1, 0)
    return rec


def begin_output(folder) -> None:
    """Start (re)writing an output folder: remove its ``summary.json`` first, so that until
    :func:`write_summary` the folder is not vouched for (an old summary must not cover new,
    partly written files); and the temporaries a killed writer left."""
    folder = Path(folder)
    with contextlib.suppress(FileNotFoundError):
        (folder / SUMMARY).unlink()
    _fsync_dir(folder)
    for p in folder.iterdir():
        if _TEMPORARY.fullmatch(p.name) and p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()


def write_summary(folder, report: dict, files, default=None) -> Path:
    """Write ``folder/summary.json`` last: ``report`` plus ``"files"``, the
    :func:`file_record` of each name in ``files`` (siblings in ``folder``).

    Parameters
    ----------
    folder : str or Path
    report : dict
        The summary's content (JSON; ``default`` converts what ``json`` cannot).
    files : iterable of str
        The sibling file names it vouches for.
    default : callable, optional
        ``json.dumps(default=...)``.
    """
    folder = Path(folder)
    report = dict(report, files={name: file_record(folder / name) for name in files})
    _fsync_dir(folder)  # the siblings' renames reach the disk before the summary's
    atomic_write(folder / SUMMARY, json.dumps(report, indent=2, default=default) + "\n")
    _fsync_dir(folder)
    return folder / SUMMARY


def _read_summary(folder: Path) -> dict:
    p = folder / SUMMARY
    try:
        summary = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise OutputError(f"{p}: missing: the folder was not finished (a run killed or "
                          "interrupted while writing, or still running); run it again",
                          [f"{SUMMARY}: missing"]) from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise OutputError(f"{p}: unreadable ({exc})", [f"{SUMMARY}: unreadable"]) from None
    if not isinstance(summary, dict) or not isinstance(summary.get("files"), dict):
        raise OutputError(f"{p}: records no \"files\" (written by an older smic that did not "
                          "vouch for its siblings); run it again to check it",
                          [f"{SUMMARY}: no files record"])
    return summary


def check_files(folder, names=None) -> list[str]:
    """The problems of ``folder``'s files against its ``summary.json``: one line per file that
    is missing or whose size, row count or SHA-256 differs (empty: consistent).

    Parameters
    ----------
    folder : str or Path
    names : iterable of str, optional
        Check only these of the vouched files (default: all of them).

    Raises
    ------
    OutputError
        ``summary.json`` is missing, unreadable or records no files.
    """
    folder = Path(folder)
    vouched = _read_summary(folder)["files"]
    problems = []
    for name in vouched if names is None else names:
        want = vouched.get(name)
        if want is None:
            continue
        try:
            got = file_record(folder / name)
        except FileNotFoundError:
            problems.append(f"{name}: missing")
            continue
        except OSError as exc:
            problems.append(f"{name}: unreadable ({exc.strerror or exc})")
            continue
        for key in ("size", "rows", "sha256"):
            if key in want and got.get(key) != want[key]:
                problems.append(f"{name}: {key} {got.get(key)} where {SUMMARY} records "
                                f"{want[key]}")
                break
    return problems


def verify_output(folder) -> dict:
    """Check an output folder of ``smic run``, ``smic sweep`` or ``smic reproduce`` against its
    ``summary.json`` (CLI: ``smic check DIR``).

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    dict
        The ``"files"`` record of ``summary.json`` (name -> size, sha256, rows) when every file
        it vouches for is present and unchanged.

    Raises
    ------
    OutputError
        Naming each file that is missing or differs (``.problems``: one line each), or a
        missing or unreadable ``summary.json`` (an unfinished folder).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise OutputError(f"{folder}: not a directory", [f"{folder}: not a directory"])
    files = _read_summary(folder)["files"]
    problems = check_files(folder)
    if problems:
        raise OutputError(f"{folder}: inconsistent with its {SUMMARY}: " + "; ".join(problems),
                          problems)
    return files
