"""Who may have written a cache entry: the check made before a cached library is loaded.

``dlopen`` runs a library's constructors, so a cached library is loaded only if nobody but
the user (or an owner the user trusts) can have written it: the cache root, its ``models``
folder, the entry, its ``build.json`` and the library must be owned by the current user, by
root, or by a uid of ``$SMIC_CACHE_TRUSTED_UIDS``, and must not be writable by the group or by
others unless ``$SMIC_CACHE_TRUST_SHARED=1`` (docs/cache.md, as git's ``safe.directory``).
The functions here return a problem (a sentence) or None; :mod:`smic.compile` raises.
"""

from __future__ import annotations

import os
import pwd
import stat
from pathlib import Path

from .exceptions import ConfigError

TRUSTED_UIDS_ENV = "SMIC_CACHE_TRUSTED_UIDS"
TRUST_SHARED_ENV = "SMIC_CACHE_TRUST_SHARED"
_TRUE, _FALSE = ("1", "true", "yes", "on"), ("", "0", "false", "no", "off")


def trusted_uids() -> frozenset[int] | None:
    """The owners whose cache files are loaded: the current user, root and
    ``$SMIC_CACHE_TRUSTED_UIDS`` (uids or user names, comma or space separated); None for
    ``*`` (any owner)."""
    raw = os.environ.get(TRUSTED_UIDS_ENV, "")
    uids = {os.geteuid(), 0}
    for item in raw.replace(",", " ").split():
        if item == "*":
            return None
        if item.isdigit():
            uids.add(int(item))
            continue
        try:
            uids.add(pwd.getpwnam(item).pw_uid)
        except KeyError:
            raise ConfigError(f"{TRUSTED_UIDS_ENV} = {raw!r}: {item!r} is neither a uid nor a "
                              "user name; expected uids or user names separated by commas, "
                              "or * (trust every owner)") from None
    return frozenset(uids)


def trust_shared() -> bool:
    """``$SMIC_CACHE_TRUST_SHARED``: whether group- or world-writable cache files are loaded."""
    raw = os.environ.get(TRUST_SHARED_ENV, "")
    if raw.strip().lower() in _TRUE:
        return True
    if raw.strip().lower() in _FALSE:
        return False
    raise ConfigError(f"{TRUST_SHARED_ENV} = {raw!r}: expected 1 (load group- or "
                      "world-writable cache entries: a shared cache) or 0 / unset")


def _owner(uid: int) -> str:
    try:
        return f"uid {uid} ({pwd.getpwuid(uid).pw_name})"
    except KeyError:
        return f"uid {uid}"


def problem(path: Path, kind: str, *, follow: bool = False) -> str | None:
    """Why ``path`` must not be trusted, or None.

    Parameters
    ----------
    path : Path
        A cache folder or file.
    kind : {"dir", "file"}
        What it must be; a symbolic link is refused unless ``follow`` (the cache root may be a
        link, an entry or its files may not: the check is of what ``dlopen`` opens).
    """
    try:
        st = path.stat() if follow else path.lstat()
    except OSError as exc:
        return f"{path} cannot be read ({exc.strerror})"
    want = stat.S_ISDIR if kind == "dir" else stat.S_ISREG
    if not want(st.st_mode):
        return f"{path} is not a {'folder' if kind == 'dir' else 'regular file'}"
    mode = f"mode {stat.filemode(st.st_mode)} ({oct(stat.S_IMODE(st.st_mode))})"
    uids = trusted_uids()
    if uids is not None and st.st_uid not in uids:
        return (f"{path} is owned by {_owner(st.st_uid)}, not by you ({_owner(os.geteuid())}) "
                f"or a trusted owner; {mode}")
    if st.st_mode & 0o022 and not trust_shared():
        return f"{path} is writable by its group or by others ({mode}), owned by " \
               f"{_owner(st.st_uid)}"
    return None


def entry_problem(entry: Path, library: Path) -> str | None:
    """Why the cache entry ``entry`` (its folder, ``build.json`` and ``library``) must not be
    loaded, or None (the cache root is checked apart, :func:`root_problem`)."""
    return (problem(entry, "dir") or problem(entry / "build.json", "file")
            or problem(library, "file"))


def root_problem(root: Path) -> str | None:
    """Why the cache root (and its ``models`` folder, if there) must not be used, or None."""
    return problem(root, "dir", follow=True) or (
        problem(root / "models", "dir") if os.path.lexists(root / "models") else None)


def private_mode(path: Path) -> None:
    """Take group and other write permission off what a build wrote (a umask of 002 would
    leave it group-writable, and so untrusted); kept as is for a trusted shared cache."""
    if trust_shared():
        return
    for p in [path, *path.rglob("*")]:
        st = p.lstat()
        if not stat.S_ISLNK(st.st_mode) and st.st_mode & 0o022:
            os.chmod(p, stat.S_IMODE(st.st_mode) & ~0o022)


def hint(name: str) -> str:
    """What the user can do about an untrusted entry of model ``name``."""
    return (f"smic does not load a library another user could have written (dlopen runs its "
            f"code). If it is a shared cache you trust, set {TRUSTED_UIDS_ENV}=<owner uid> "
            f"(another owner) and/or {TRUST_SHARED_ENV}=1 (group-writable); otherwise remove "
            f"the build: `smic cache clear --model {name}` or smic.compile_model(..., "
            "force=True) (docs/cache.md)")
