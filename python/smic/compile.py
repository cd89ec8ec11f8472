"""Bring your own robot: compile a model description at run time into a per-user cache.

:func:`compile_model` runs the code generator of the build (``smic_codegen.emit.generate_model``)
on a :class:`smic.ModelSpec`, compiles the C with the system compiler into a shared library, and
loads it into the core through the model ABI the built-ins use (``smic_model_entry``: function
table + manifest, ``codegen/smic_codegen/abi/smic_model_abi.h``).  Everything else — configs,
``simulate``, sweeps, plots, the model API — then works on the returned :class:`smic.Model` by its
name, as on a built-in.

The cache
---------
One directory per build under ``<cache>/models/<name>-<key16>/``, where ``<cache>`` is
``$SMIC_CACHE_DIR``, else ``$XDG_CACHE_HOME/smic``, else ``~/.cache/smic``.  The key is the SHA-256
of everything the library depends on: the canonical description, the code generator's sources
and the ABI header, the CasADi version, the compiler's identity (path and ``--version``),
environment (:data:`COMPILER_ENV`) and flags, and the smic version.  A second call with the
same key loads the cached library without importing CasADi (well under 100 ms).
``build.json`` records the key and the SHA-256 of the library; an entry whose library is
missing or does not match is treated as corrupted and rebuilt.  Builds (and clears) are
serialised per key by an exclusive ``flock`` on ``<entry>.lock``, loads hold it shared, and
builds are published by an atomic rename, so concurrent processes compiling the same model
build it once and all load it.

Trust (docs/cache.md): ``dlopen`` runs a library's constructors, so a library is loaded only if
its entry passes :mod:`smic._cache_trust` (owner and mode, like git's ``safe.directory``), and
the core then checks that it is the requested model and build (its compiled-in
``smic_build_key``) before registering it.

Variant groups: what is compiled
--------------------------------
The closed loop comes in variants (general, rigid plant, nominal fast path, ...), each in a
variant group of ``smic_codegen.sources``.  By default a library holds the groups a default run
calls (``DEFAULT_GROUPS``) and the model API; a run, sweep or stability check that needs
another group compiles it on first use (:func:`ensure_functions`, logged at INFO): a *superset*
build (one library, one function table: the registry always knows what is in it, so a missing
function can never be called) under its own key, which reuses the object files of the earlier
build whose C is unchanged (each function's file does not depend on the groups), so only the
new group is compiled.  ``compile_model(spec, variants="all")`` builds every group at once.
``build.json`` records the time of each step: ``seconds`` = codegen, one entry per C file
(``files``: wall time; ``files_cpu``: the compiler's CPU time, 0 for a reused object), link,
compile (wall time of the C compiles and the link), total.
"""

from __future__ import annotations

import dataclasses
import fcntl
import functools
import hashlib
import json
import logging
import os
import platform
import secrets
import shlex
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Mapping

from . import _cache_trust, _core
from .exceptions import ConfigError, SmicError
from .models import Model, register_loaded

# casadi-free: the file plan of the generator (cache keys are computed without CasADi)
from smic_codegen.sources import (DEFAULT_GROUPS, ISA_FLAGS, UNIT_FLAGS,  # noqa: E402
                                   VARIANT_GROUPS)

log = logging.getLogger("smic.compile")

#: Optimisation flags of the generated C per kind of file (smic_codegen.sources.UNIT_FLAGS, the
#: table codegen/CMakeLists.txt reads too), so a built-in re-described as a user model gives
#: bitwise identical results: C_FLAGS for the stage functions, RARE_C_FLAGS for the rest.
C_FLAGS = UNIT_FLAGS["stage"]
RARE_C_FLAGS = UNIT_FLAGS["rare"]
#: flags of a runtime model library on top of C_FLAGS (no -w: the generated C compiles without
#: warnings, and a warning that appears is logged by _run)
SHARED_FLAGS = ("-fPIC", "-DSMIC_MODEL_SHARED")
#: extra flags of the lane-form files (``*_lanes.c``, as codegen/CMakeLists.txt): no a*b+c
#: contraction in its AVX2 / AVX-512 bodies, so lanes equal the scalar code bit for bit; no
#: note on the vector-argument ABI (its vector functions are always inlined)
LANE_FLAGS = ("-ffp-contract=off", "-Wno-psabi")
#: per lane width, the instruction set a user model's lane file is compiled for (one body, no
#: other widths; width 2: the baseline, SSE2 on x86-64 and NEON on AArch64)
LANE_TARGET_FLAGS = {2: (), 4: ("-mavx2",), 8: ("-mavx512f",)}


class CompileError(SmicError, RuntimeError):
    """A model could not be generated, compiled or loaded (the message says which step and why)."""


# --- locations and fingerprints --------------------------------------------------------------
def cache_dir() -> Path:
    """The model cache: ``$SMIC_CACHE_DIR``, ``$XDG_CACHE_HOME/smic`` or ``~/.cache/smic``."""
    env = os.environ.get("SMIC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg).expanduser() / "smic"
    try:
        return Path.home() / ".cache" / "smic"
    except RuntimeError:  # no HOME and no passwd entry
        raise CompileError("no model cache: HOME is not set and the user has no home "
                           "folder; set SMIC_CACHE_DIR to a writable folder") from None


def _prepare_root(root: Path) -> None:
    """Create the cache ``root`` (and ``models/``) if needed and check it may be used (owner,
    mode: :mod:`smic._cache_trust`); CompileError saying what is wrong and what to do."""
    _cache_trust.trusted_uids(), _cache_trust.trust_shared()  # ConfigError for a bad setting
    for d in (root, root / "models"):
        if os.path.lexists(d) and not d.is_dir():
            raise CompileError(f"model cache {root}: {d} is a file, not a folder; remove it or "
                               "set SMIC_CACHE_DIR (or cache=) to a folder")
    made = not root.exists()
    try:
        (root / "models").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        if not (root / "models").is_dir():  # read-only: a cache of hits may still be used
            raise CompileError(f"model cache {root} cannot be created ({exc.strerror}); set "
                               f"SMIC_CACHE_DIR (or cache=) to a writable folder"
                               f"{' (HOME is not writable?)' if _is_home_cache(root) else ''}"
                               ) from None
    if made:  # a umask of 002 would leave it group-writable, and so untrusted
        _cache_trust.private_mode(root)
    bad = _cache_trust.root_problem(root)
    if bad:
        raise CompileError(f"model cache {root} is not trusted: {bad}. Use a cache of your own "
                           "(SMIC_CACHE_DIR or cache=), or, for a cache shared on purpose, "
                           f"set {_cache_trust.TRUSTED_UIDS_ENV}=<owner uid> and/or "
                           f"{_cache_trust.TRUST_SHARED_ENV}=1 (docs/cache.md)")


def _is_home_cache(root: Path) -> bool:
    """Whether ``root`` is the default under HOME (its error then names HOME)."""
    try:
        return root == Path.home() / ".cache" / "smic"
    except RuntimeError:
        return False


def _codegen_dir() -> Path:
    import smic_codegen

    return Path(smic_codegen.__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def _codegen_fingerprint(root: str) -> str:
    """SHA-256 of the code generator's files: its sources, templates and the ABI header (what
    generated code depends on)."""
    h = hashlib.sha256()
    base = Path(root)
    # every file, not only *.py / *.h: a template or table the generator reads counts too
    for f in sorted(base.rglob("*")):
        if "__pycache__" in f.parts or f.suffix == ".pyc" or not f.is_file():
            continue
        h.update(str(f.relative_to(base)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _casadi_version() -> str:
    try:
        return metadata.version("casadi")
    except metadata.PackageNotFoundError:
        raise CompileError("casadi is not installed: smic.compile_model needs it to generate "
                           "the model's code (pip install 'casadi>=3.6,<3.9')") from None


@functools.lru_cache(maxsize=None)
def _compiler(cc_env: str | None) -> tuple[tuple[str, ...], str]:
    """(command, identity) of the C compiler: ``$CC`` if set, else cc, gcc or clang on PATH."""
    if cc_env:
        cmd = tuple(shlex.split(cc_env))
        exe = shutil.which(cmd[0]) if cmd else None
        if exe is None:
            raise CompileError(f"CC = {cc_env!r}: no such compiler on PATH; set CC to a C "
                               "compiler (e.g. gcc) or unset it to use cc/gcc/clang")
        cmd = (exe, *cmd[1:])
    else:
        exe = next((p for p in map(shutil.which, ("cc", "gcc", "clang")) if p), None)
        if exe is None:
            raise CompileError(
                "no C compiler found (looked for $CC, cc, gcc, clang on PATH): "
                "smic.compile_model compiles the generated model code with one. Install it — "
                "Debian/Ubuntu: `sudo apt-get install gcc`; Fedora: `sudo dnf install gcc`; "
                "conda: `conda install c-compiler` — or set CC to its path.")
        cmd = (exe,)
    try:
        out = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CompileError(f"C compiler {cmd[0]} does not run: {exc}") from None
    if out.returncode != 0:
        raise CompileError(f"C compiler {cmd[0]} --version failed: {out.stderr.strip()[:500]}")
    ident = os.path.realpath(cmd[0]) + " " + " ".join(cmd[1:]) + " | " + \
        (out.stdout.strip().splitlines() or [""])[0]
    return cmd, ident


#: environment variables of gcc / clang that change what is compiled or linked (header and
#: library search paths, the compiler's own programs); CFLAGS / LDFLAGS are not read at all
COMPILER_ENV = ("CPATH", "C_INCLUDE_PATH", "GCC_EXEC_PREFIX", "COMPILER_PATH", "LIBRARY_PATH")


def _compiler_env() -> dict:
    """The set :data:`COMPILER_ENV` variables (in the key: a planted ``math.h`` on ``CPATH``
    is another build)."""
    return {k: os.environ[k] for k in COMPILER_ENV if os.environ.get(k)}


def _compiler_ident() -> tuple[tuple[str, ...], str]:
    """(command, identity) of the compiler, the identity with the compiler environment."""
    cmd, ident = _compiler(os.environ.get("CC"))
    env = _compiler_env()
    return cmd, ident + (" | env " + json.dumps(env, sort_keys=True) if env else "")


# --- the description ---------------------------------------------------------------------------
def _as_spec(spec):
    from smic_codegen.spec import ModelSpec, SpecError

    # flattened: URDF arms expanded into joints and bodies, so the key covers the URDF's
    # contents (not its path) and the description stored with the build is self-contained
    try:
        if isinstance(spec, ModelSpec):
            return spec.flattened()
        if isinstance(spec, Mapping):
            return ModelSpec.from_dict(dict(spec)).flattened()
        if isinstance(spec, (str, os.PathLike)):
            path = Path(spec)
            if not path.is_file():
                raise ConfigError(f"model spec {str(spec)!r}: no such file (expected a TOML "
                                  "model description, a dict or a smic.ModelSpec)")
            return ModelSpec.from_toml(path).flattened()
    except SpecError as exc:
        run_keys = _config_only_keys(spec)
        if run_keys:  # a run config handed over as a model description: say so
            raise ConfigError(f"{_where(spec)}: this is a run config ({', '.join(run_keys)}), "
                              "not a model description; use `smic run` (smic.load_config) on "
                              "it, or give smic compile the file its model_file names") from None
        raise ConfigError(str(exc)) from exc
    raise ConfigError(f"model spec: expected a smic.ModelSpec, a dict or the path of a TOML "
                      f"description, got {type(spec).__name__}")


def _where(spec) -> str:
    return str(spec) if isinstance(spec, (str, os.PathLike)) else "model spec"


def _config_only_keys(spec) -> list[str]:
    """The top-level keys of ``spec`` (a dict or a TOML file) that only a run config has."""
    from smic_codegen.spec import ModelSpec, SpecError
    from smic_codegen.spec_io import read_toml

    from .config import DOCUMENT_KEYS, SECTIONS, TOP_LEVEL

    try:
        d = dict(spec) if isinstance(spec, Mapping) else read_toml(Path(spec))[0]
    except SpecError:  # unreadable: the SpecError that brought us here says why
        return []
    description = {f.name for f in dataclasses.fields(ModelSpec)}
    return [k for k in d if k in {*DOCUMENT_KEYS, *TOP_LEVEL, *SECTIONS} - description]


def _lane_target() -> dict:
    """The lane forms ``compile_model(..., lanes=True)`` builds on this CPU: its widest native
    width (``_core.native_lane_width()``) and the flags of that instruction set.  In the cache
    key, so a CPU with other vector units builds its own entry."""
    width = int(_core.native_lane_width())
    if platform.machine().lower() not in ("x86_64", "amd64"):  # the -m flags are x86's
        width = 2
    return {"width": width, "flags": [*LANE_FLAGS, *LANE_TARGET_FLAGS[width]]}


def _isa() -> str:
    """The instruction-set tier a user model's stage units are compiled for: this machine's
    (``_core.isa_tier()``: the CPU's, capped by ``SMIC_ISA``; smic_codegen.sources
    "Instruction-set tiers").  In the cache key (through the flags), so a CPU of another tier
    builds its own entry, and the core refuses the library where its tier cannot run."""
    if platform.machine().lower() not in ("x86_64", "amd64"):  # the tiers are x86-64's
        return "baseline"
    try:
        return str(_core.isa_tier())
    except ValueError as exc:  # SMIC_ISA names no tier
        raise ConfigError(str(exc)) from None


def _unit_flags() -> dict:
    """Flags per kind of C file (as compiled: C_FLAGS / RARE_C_FLAGS, e.g. patched by a test;
    the stage units with their instruction-set tier's, :func:`_isa`)."""
    return {"stage": (*C_FLAGS, *ISA_FLAGS[_isa()]), "rare": tuple(RARE_C_FLAGS)}


def build_key(spec, lanes: bool = False, variants=DEFAULT_GROUPS) -> tuple[str, dict]:
    """The cache key of a description (hex SHA-256) and the record it hashes.

    ``lanes``: the build with the lane forms (:func:`_lane_target`); without, the record (and
    key) has no ``lanes`` entry.  ``variants``: the variant groups the library holds.
    """
    cmd, ident = _compiler(os.environ.get("CC"))
    env = _compiler_env()
    record = {
        "spec": spec.flattened().to_dict(),  # URDF contents, not paths
        "codegen": _codegen_fingerprint(str(_codegen_dir())),
        "casadi": _casadi_version(),
        "compiler": ident,
        "flags": {k: [*v, *SHARED_FLAGS] for k, v in _unit_flags().items()},
        "abi": int(_core.MODEL_ABI_VERSION),
        "smic": _smic_version(),
        "variants": list(_groups(variants)),
        "isa": _isa(),
    }
    if env:  # absent when unset: the keys of a plain environment stay as they were
        record["compiler_env"] = env
    if lanes:
        record["lanes"] = _lane_target()
    return _record_key(record), record


def _record_key(record: dict) -> str:
    """The key of a build record (also to check a ``build.json``: its key is its record's)."""
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _smic_version() -> str:
    from ._version import __version__

    return __version__


# --- cache entries -----------------------------------------------------------------------------
@dataclass(frozen=True)
class CacheEntry:
    """One compiled model in the cache."""

    name: str
    key: str
    path: Path
    size_bytes: int
    created: str
    ok: bool  # library present and matching its recorded SHA-256
    compile_seconds: float | None = None
    #: the variant groups the library holds, and whether it has the lane forms
    variants: tuple = ()
    lanes: bool = False


def _entry_dir(root: Path, name: str, key: str) -> Path:
    return root / "models" / f"{name}-{key[:16]}"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _read_build(entry: Path) -> dict:
    """The entry's ``build.json`` ({} if missing, unreadable, truncated or not an object; the
    fields a reader uses have their types, else they are left out)."""
    try:
        b = json.loads((entry / "build.json").read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(b, dict):
        return {}
    kinds = {"name": str, "key": str, "library": str, "library_sha256": str, "created": str,
             "record": dict, "variants": list, "seconds": dict, "objects": dict}
    return {k: v for k, v in b.items() if k not in kinds or isinstance(v, kinds[k])}


def _plain_name(name: str) -> bool:
    """A file name inside its folder: no path separator, not ``.`` or ``..``, no NUL."""
    return bool(name) and name not in (".", "..") and "/" not in name and "\0" not in name \
        and (os.altsep is None or os.altsep not in name)


def _valid(entry: Path, key: str | None = None) -> Path | None:
    """The entry's library if the entry is complete and intact, else None: ``build.json``'s
    key is its record's and the entry's name, its ``library`` a plain file name in the entry,
    a regular file of the recorded SHA-256."""
    b = _read_build(entry)
    bkey, record, name = b.get("key"), b.get("record"), b.get("name", "")
    if not bkey or (key is not None and bkey != key) or record is None \
            or _record_key(record) != bkey or entry.name != f"{name}-{bkey[:16]}":
        return None
    if not _plain_name(b.get("library", "")):
        return None
    lib = entry / b["library"]
    try:
        if lib.is_file() and not lib.is_symlink() and _sha256(lib) == b.get("library_sha256"):
            return lib
    except OSError:
        return None
    return None


def _lock_file(path: Path, create: bool):
    """The lock file ``path`` opened (None: it does not exist and cannot be created, a
    read-only cache: nobody can change it, so no lock is needed)."""
    try:
        return open(path, "a+") if create else open(path)
    except FileNotFoundError:
        return None
    except OSError:
        if not create:
            return None
        return _lock_file(path, False)


@contextmanager
def _locked(path: Path, shared: bool = False):
    """Hold ``flock`` on ``path``: exclusive (build, clear) or shared (load).  Retried if the
    file was removed meanwhile (clear_cache unlinks it), so two holders never lock two files."""
    while True:
        f = _lock_file(path, create=True)
        if f is None:
            if not shared:
                raise CompileError(f"model cache {path.parent.parent}: cannot create the lock "
                                   f"file {path} (read-only cache?); set SMIC_CACHE_DIR (or "
                                   "cache=) to a writable folder")
            yield
            return
        fcntl.flock(f.fileno(), fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        try:
            same = os.fstat(f.fileno()).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        f.close()  # unlinked or replaced while we waited: lock the file now there
    try:
        yield
    finally:
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        f.close()


def cache_entries(root: str | os.PathLike | None = None) -> list[CacheEntry]:
    """Every compiled model in the cache (default :func:`cache_dir`), oldest first."""
    base = Path(root) if root is not None else cache_dir()
    out = []
    for d in sorted((base / "models").glob("*-*")):
        if not d.is_dir() or ".tmp-" in d.name:
            continue
        b = _read_build(d)
        total = b.get("seconds", {}).get("total")
        out.append(CacheEntry(
            name=b.get("name", d.name.rsplit("-", 1)[0]), key=b.get("key", ""), path=d,
            size_bytes=_tree_size(d), created=b.get("created", ""), ok=_valid(d) is not None,
            compile_seconds=total if isinstance(total, (int, float)) else None,
            variants=tuple(g for g in b.get("variants", ()) if isinstance(g, str)),
            lanes="lanes" in b.get("record", {})))
    return sorted(out, key=lambda e: e.created)


def _tree_size(d: Path) -> int:
    """Bytes under ``d``; files removed meanwhile (a concurrent clear) count 0."""
    size = 0
    for f in d.rglob("*"):
        try:
            size += f.stat().st_size if f.is_file() else 0
        except OSError:
            pass
    return size


def clear_cache(name: str | None = None, root: str | os.PathLike | None = None) -> int:
    """Remove the cached builds (of model ``name`` only, if given); return how many.

    Libraries already loaded into this process stay usable (they are mapped in memory)."""
    removed = 0
    base = Path(root) if root is not None else cache_dir()
    for e in cache_entries(base):
        if name is None or e.name == name:
            lock = e.path.with_name(e.path.name + ".lock")
            with _locked(lock):  # loads hold it shared: none is half-way through a dlopen
                shutil.rmtree(e.path, ignore_errors=True)
                lock.unlink(missing_ok=True)
            removed += 1
    _remove_stale_temporaries(base, name)
    return removed


def _remove_stale_temporaries(root: Path, name: str | None = None) -> None:
    """Remove the ``<entry>.tmp-*`` folders of builds that no longer run (a killed compile):
    a live build holds its entry's lock, so a folder whose lock can be taken is stale."""
    for tmp in (root / "models").glob(f"{name or ''}*.tmp-*"):
        entry = tmp.name.split(".tmp-", 1)[0]
        if name is not None and entry.rsplit("-", 1)[0] != name:
            continue
        f = _lock_file(tmp.with_name(entry + ".lock"), create=True)
        if f is None:
            continue
        with f:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # held: that build is running
                continue
            log.info("smic: removing %s (left by a build that did not finish)", tmp)
            shutil.rmtree(tmp, ignore_errors=True)


# --- compile -----------------------------------------------------------------------------------
def _run(cmd: list[str], cwd: Path, what: str) -> float:
    """Run a compiler command in ``cwd``; return its CPU time [s] (user + system, so a loaded
    machine does not inflate it)."""
    import tempfile

    with tempfile.TemporaryFile("w+") as fout, tempfile.TemporaryFile("w+") as ferr:
        try:
            proc = subprocess.Popen(cmd, cwd=cwd, stdout=fout, stderr=ferr, text=True)
        except OSError as exc:
            raise CompileError(f"{what}: cannot run {cmd[0]}: {exc}") from None
        _, status, usage = os.wait4(proc.pid, 0)  # the child's own resource usage
        proc.returncode = os.waitstatus_to_exitcode(status)
        fout.seek(0)
        ferr.seek(0)
        stdout, stderr = fout.read(), ferr.read()
    if proc.returncode != 0:
        (cwd / "compile.log").write_text(" ".join(cmd) + "\n" + stdout + stderr)
        raise CompileError(f"{what} failed (exit {proc.returncode}); command: {' '.join(cmd)}\n"
                           f"{(stderr or stdout).strip()[-2000:]}")
    if stderr.strip():  # warnings of a successful compile: not silenced, not fatal
        log.warning("%s: compiler warnings:\n%s", what, stderr.strip()[-2000:])
    return usage.ru_utime + usage.ru_stime


def _groups(variants) -> tuple[str, ...]:
    """``variants`` ("all", or a sequence of group names) as groups in VARIANT_GROUPS order."""
    if isinstance(variants, str):
        if variants != "all":
            raise ConfigError(f"variants = {variants!r}: expected 'all' or a list of variant "
                              f"groups ({', '.join(VARIANT_GROUPS)})")
        return VARIANT_GROUPS
    try:
        names = list(variants)
    except TypeError:
        names = None
    if names is None or not all(isinstance(g, str) for g in names) or \
            any(g not in VARIANT_GROUPS for g in names):
        raise ConfigError(f"variants = {variants!r}: expected 'all' or a list of the variant "
                          f"groups {', '.join(VARIANT_GROUPS)}")
    return tuple(g for g in VARIANT_GROUPS if g in names or g in DEFAULT_GROUPS)


def _object_key(ident: str, flags, src: Path) -> str:
    """What an object file depends on: compiler, flags, the C file and its own header."""
    h = hashlib.sha256(json.dumps([ident, list(flags)]).encode())
    h.update(src.read_bytes())
    hdr = src.with_suffix(".h")
    if hdr.exists():
        h.update(hdr.read_bytes())
    return h.hexdigest()


def _reusable_objects(root: Path, name: str) -> dict:
    """``{object key: path}`` of the object files kept by the intact builds of model ``name``
    (a superset build compiles only the files that changed)."""
    out = {}
    for d in sorted((root / "models").glob(f"{name}-*")):
        # linked into the new library: only the objects of entries nobody else could write
        if ".tmp-" in d.name or _valid(d) is None or \
                _cache_trust.problem(d, "dir") or _cache_trust.problem(d / "obj", "dir"):
            continue
        for stem_, okey in _read_build(d).get("objects", {}).items():
            obj = d / "obj" / f"{stem_}.o"
            if isinstance(okey, str) and _plain_name(stem_) and \
                    _cache_trust.problem(obj, "file") is None:
                out.setdefault(okey, obj)
    return out


def _build(spec, key: str, record: dict, tmp: Path, jobs: int, reuse: dict) -> dict:
    """Generate and compile into ``tmp``; return the build record (written as build.json).

    ``reuse``: object files of earlier builds by object key (:func:`_reusable_objects`)."""
    t0 = time.perf_counter()
    try:
        from smic_codegen.emit import ABI_DIR, generate_model
        from smic_codegen.spec_model import SpecDescription
    except ImportError as exc:
        raise CompileError(f"cannot import the code generator ({exc}); smic.compile_model needs "
                           "casadi: pip install 'casadi>=3.6,<3.9'") from None
    try:
        lane = record.get("lanes")
        gen = generate_model(SpecDescription(spec), tmp / "src",
                             lanes=(lane["width"],) if lane else (), clones=False,
                             groups=record["variants"],
                             compiled_for=None if record["isa"] == "baseline" else record["isa"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"model {spec.name}: code generation failed: {exc}") from exc
    t_gen = time.perf_counter() - t0
    cmd, ident = _compiler_ident()
    inc = [f"-I{gen.directory}", f"-I{ABI_DIR}"]
    (tmp / "obj").mkdir()
    unit_flags = _unit_flags()

    def flags_of(src: Path) -> list:
        kind = gen.kinds[src]
        if kind == "lanes":  # the stage flags, no contraction, the lane target's -m flags
            return [*unit_flags["stage"], *lane["flags"]]
        return list(unit_flags[kind])

    okeys = {src: _object_key(ident, flags_of(src), src) for src in gen.sources}
    seconds: dict = {}  # wall time per file
    cpu_seconds: dict = {}  # the compiler's CPU time per file (what a quiet machine needs)

    def cc(src: Path) -> None:
        obj = tmp / "obj" / (src.stem + ".o")
        t = time.perf_counter()
        if okeys[src] in reuse:  # the same C, compiler and flags: the object of an earlier build
            try:
                shutil.copyfile(reuse[okeys[src]], obj)
                seconds[src.name] = cpu_seconds[src.name] = 0.0
                return
            except OSError:  # that build was removed meanwhile: compile the file
                log.info("smic: %s vanished, compiling %s", reuse[okeys[src]], src.name)
        cpu = _run([*cmd, *flags_of(src), *SHARED_FLAGS, *inc, "-c", str(src), "-o", str(obj)],
                   tmp, f"compiling {src.name}")
        seconds[src.name] = round(time.perf_counter() - t, 3)
        cpu_seconds[src.name] = round(cpu, 3)

    t1 = time.perf_counter()
    # largest first, so the last file to finish is a small one and both cores stay busy
    order = sorted(gen.sources, key=lambda p: -p.stat().st_size)
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        list(pool.map(cc, order))
    lib = f"libsmic_{spec.name}.{secrets.token_hex(4)}.so"
    t_link = time.perf_counter()
    objs = [tmp / "obj" / (s.stem + ".o") for s in gen.sources]
    objs.append(_key_object(cmd, key, tmp))
    _run([*cmd, "-shared", "-o", str(tmp / lib), *map(str, objs), "-lm"], tmp,
         "linking the model library")
    t_end = time.perf_counter()
    (tmp / "spec.json").write_text(json.dumps(spec.flattened().to_dict(), indent=1) + "\n")
    return {
        "name": spec.name, "key": key, "library": lib, "library_sha256": _sha256(tmp / lib),
        "content_hash": gen.manifest["content_hash"], "record": record,
        "variants": list(record["variants"]),
        "command": [*cmd, *SHARED_FLAGS],
        "flags": {s.name: flags_of(s) for s in gen.sources},
        # kept (obj/<stem>.o) so that a build with more variant groups compiles only those
        "objects": {s.stem: okeys[s] for s in gen.sources},
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "seconds": {"codegen": round(t_gen, 3),
                    "files": {s.name: seconds[s.name] for s in order},
                    "files_cpu": {s.name: cpu_seconds[s.name] for s in order},
                    "link": round(t_end - t_link, 3), "compile": round(t_end - t1, 3),
                    "total": round(time.perf_counter() - t0, 3)},
        "python": sys.version.split()[0],
    }


def _key_object(cmd, key: str, tmp: Path) -> Path:
    """Compile the object that names the library's cache key (``smic_build_key``, checked by
    the core when the library is loaded: a library of another build never passes as this one)."""
    src = tmp / "obj" / "smic_build_key.c"
    src.write_text("/* smic: the cache key this library was built for (checked at load) */\n"
                   "__attribute__((visibility(\"default\"))) const char smic_build_key[] = "
                   f"\"{key}\";\n")
    obj = src.with_suffix(".o")
    _run([*cmd, *RARE_C_FLAGS, *SHARED_FLAGS, "-c", str(src), "-o", str(obj)], tmp,
         "compiling the key object")
    return obj


def _same_but_content(a: dict, b: dict) -> bool:
    """Two build records that differ at most in what the library holds (variant groups, lane
    forms): the same description, generator, compiler and flags."""
    def bare(r):
        return {k: v for k, v in r.items() if k not in ("variants", "lanes")}

    return bare(a) == bare(b)


def _find_cached(root: Path, spec, lanes: bool, groups) -> tuple[Path, str] | None:
    """``(entry, key)`` of an intact cached library of ``spec`` holding at least ``groups``
    (and the lane forms if ``lanes``): the entry of exactly that build (trusted or not: the
    loader says why not), else any trusted build of the same description with more groups or
    with lane forms (the same results), newest first."""
    key, record = build_key(spec, lanes=lanes, variants=groups)
    entry = _entry_dir(root, spec.name, key)
    if _valid(entry, key) is not None:
        return entry, key
    for e in sorted(cache_entries(root), key=lambda e: e.created, reverse=True):
        rec = _read_build(e.path).get("record", {})
        if e.name != spec.name or not e.ok or not _same_but_content(rec, record):
            continue
        same_cpu = ("lanes" not in rec and not lanes) or rec.get("lanes") == _lane_target()
        if set(groups) <= set(rec.get("variants", ())) and same_cpu:
            lib = _valid(e.path, e.key)
            bad = lib is not None and _cache_trust.entry_problem(e.path, lib)
            if bad:
                log.warning("smic: not using the cached build %s: %s", e.path, bad)
            elif lib is not None:
                return e.path, e.key
    return None


def compile_model(spec, *, cache: str | os.PathLike | None = None, force: bool = False,
                  jobs: int | None = None, lanes: bool = False, variants=None):
    """Generate, compile (or fetch from the cache) and load a user model.

    Parameters
    ----------
    spec : smic.ModelSpec, dict or path
        The description: a :class:`smic.ModelSpec`, its dict form, or a TOML file.
    cache : path, optional
        Cache directory (default :func:`cache_dir`).
    force : bool
        Rebuild even if the cache has this build.
    jobs : int, optional
        Parallel compiler processes (default: the number of CPUs, at most 4).
    lanes : bool
        Also build the lane forms of the closed-loop functions (``smic.sweep(..., lanes=...)``:
        W runs per call, bit for bit the single runs) at this CPU's widest native width, ``W``
        = ``_core.native_lane_width()``: about 2.5 times the compile CPU time (two more C files).  False (the default) builds
        none, but loads a cached build that has them if there is one (the same results; a
        config's ``model_file`` then keeps the lanes of an earlier ``lanes=True``).
    variants : None, "all" or sequence of str
        The closed-loop variant groups to build (``smic_codegen.sources.VARIANT_GROUPS``; the
        default groups are always included).  None (the default): the default groups, or any
        cached build with more; the others are compiled on first use by the runs that need them
        (:func:`ensure_functions`).  "all": every group (what the built-ins hold).

    Returns
    -------
    smic.Model
        Registered under ``spec.name``; ``smic.get_model(name)`` returns it from now on in this
        process.  ``model.spec`` is the description, ``model.library`` the loaded library.

    Raises
    ------
    ConfigError
        Invalid description (names the field), or its name is a built-in model's, or bad
        ``jobs``, ``lanes`` or ``variants``.
    CompileError
        No C compiler or CasADi, the compiler failed (the message has its output), or the
        library cannot be loaded.
    """
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError(f"jobs = {jobs!r}: expected a whole number >= 1 of compiler "
                          "processes (or None: one per CPU, at most 4)")
    groups = _groups(DEFAULT_GROUPS if variants is None else variants)
    spec = _as_spec(spec)
    if _core.is_builtin_model(spec.name):
        raise ConfigError(f"name = {spec.name!r}: that is a built-in model; give the user model "
                          f"another name (built-ins: {', '.join(_builtins())})")
    if not isinstance(lanes, bool):
        raise ConfigError(f"lanes = {lanes!r}: expected True (also build the lane forms) or "
                          "False")
    root = Path(cache).expanduser() if cache is not None else cache_dir()
    _prepare_root(root)
    loaded, held, held_lanes = ((None, (), False) if force
                                else _loaded_superset(root, spec, lanes, groups))
    if loaded is not None:  # never replace a loaded build by one with fewer variant groups
        return loaded
    # nor by one lacking what it holds (e.g. lanes=True after variants="all"): keep it
    groups, lanes = _groups([*groups, *held]), lanes or held_lanes
    # a clear or a forced rebuild elsewhere may remove an entry between finding and loading
    # it, and an entry whose library is not its build is removed: look again, a few times
    for _ in range(_ATTEMPTS):
        found = None if force else _find_cached(root, spec, lanes, groups)
        if found is None:
            core = _build_and_load(spec, root, lanes, groups, jobs, force)
        else:
            with _locked(_lock_of(found[0]), shared=True):
                core = _load_entry(spec, *found)
        if core is not None:
            return register_loaded(Model(core))
        force = False
    raise CompileError(f"model {spec.name}: the cache entry in {root} kept changing while it "
                       f"was loaded ({_ATTEMPTS} attempts: another process clearing or "
                       "rebuilding it?); try again")


#: how often compile_model looks for an entry again that vanished or failed its check
_ATTEMPTS = 3


def _lock_of(entry: Path) -> Path:
    return entry.with_name(entry.name + ".lock")


def _build_and_load(spec, root: Path, lanes: bool, groups, jobs, force: bool):
    """Build the entry of exactly this build (unless another process just did) and load it,
    under the entry's lock; the core model, or None if the build does not load as itself."""
    key, record = build_key(spec, lanes=lanes, variants=groups)
    entry = _entry_dir(root, spec.name, key)
    _remove_stale_temporaries(root)  # of every model: a killed compile leaves one
    with _locked(_lock_of(entry)):
        lib = None if force else _valid(entry, key)  # another process may have built it
        if lib is None:
            _build_entry(spec, key, record, root, entry, jobs)
        return _load_entry(spec, entry, key)


def _load_entry(spec, entry: Path, key: str):
    """Load the entry's library as model ``spec.name`` of build ``key`` (the caller holds the
    entry's lock): the core model; None if the entry vanished, or if its library is not that
    model and build (then the entry is removed, and rebuilt by the caller).

    Raises
    ------
    CompileError
        The entry is not trusted (:mod:`smic._cache_trust`: checked before ``dlopen``, which
        runs the library's code), or the library does not load.
    """
    lib = _valid(entry, key)
    if lib is None:
        return None
    bad = _cache_trust.entry_problem(entry, lib)
    if bad:
        raise CompileError(f"model {spec.name}: refusing to load the cached build {entry}: "
                           f"{bad}. {_cache_trust.hint(spec.name)}")
    try:
        return _core.load_model_library(str(lib), spec.name, key)
    except _core.LibraryMismatch as exc:
        log.warning("smic: %s; removing the cache entry %s (rebuilt)", exc, entry)
        shutil.rmtree(entry, ignore_errors=True)
        return None
    except (RuntimeError, ValueError) as exc:
        raise CompileError(f"model {spec.name}: {exc}") from None


def _loaded_superset(root: Path, spec, lanes: bool, groups):
    """``(model, held, held_lanes)``: the model registered under ``spec.name`` if it is an intact build in
    the cache ``root`` of the same record (description, generator, compiler, flags) holding at
    least ``groups`` (and lane forms if ``lanes``), else None — loading a smaller build would
    take functions away from the running process; ``held``: the variant groups of that loaded
    build of the same record (also when it is not a superset), else (); ``held_lanes``: whether
    that build has lane forms."""
    from .models import get_model

    if spec.name not in _core.list_models():
        return None, (), False
    m = get_model(spec.name)
    entry = Path(m.library).parent if m.library else None
    if entry is None or entry.parents[1] != root:
        return None, (), False
    b = _read_build(entry)
    if not b or _valid(entry, b.get("key")) is None:
        return None, (), False
    _, record = build_key(spec, lanes=lanes, variants=groups)
    rec = b.get("record", {})
    if not _same_but_content(rec, record):
        return None, (), False
    # what the loaded library holds (its manifest), not what build.json claims
    held = tuple(m.manifest.get("variants", {}).get("built", ()))
    held_lanes = bool(m.manifest.get("lanes", {}).get("widths"))
    if not set(groups) <= set(held) or (lanes and not held_lanes):
        return None, held, held_lanes
    return m, held, held_lanes


def _last_build_seconds(root: Path, name: str) -> float | None:
    """The wall time of the newest build of model ``name`` in ``builds.log`` [s], if any."""
    try:
        lines = (root / "builds.log").read_text().splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        parts = line.split()
        if len(parts) >= 4 and parts[1] == name and parts[3].endswith("s"):
            try:
                return float(parts[3][:-1])
            except ValueError:
                return None
    return None


def _announce_build(spec, record: dict, root: Path) -> str:
    """One line on stderr before a compile (a wait of seconds is never silent); returns the
    build's description for the line that reports it done."""
    what = f"{spec.name} ({', '.join(record['variants'])}{' + lanes' if 'lanes' in record else ''})"
    last = _last_build_seconds(root, spec.name)
    took = f"~{last:.0f} s like its last build" if last is not None else \
        "a few seconds to a minute, by the model's size"
    print(f"smic: compiling {what}, first use of this build: {took} ...", file=sys.stderr,
          flush=True)
    return what


def _build_entry(spec, key: str, record: dict, root: Path, entry: Path, jobs) -> Path:
    """Build ``entry`` (the caller holds its lock); return its verified library."""
    tmp = entry.with_name(f"{entry.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}")
    try:
        if os.path.lexists(entry):
            log.info("smic: rebuilding %s (cache entry %s is incomplete, corrupted or forced)",
                     spec.name, entry)
            shutil.rmtree(entry) if entry.is_dir() and not entry.is_symlink() else entry.unlink()
        tmp.mkdir(parents=True)
    except OSError as exc:
        raise CompileError(f"model {spec.name}: cannot write the cache entry {entry} "
                           f"({exc.strerror}): is the cache read-only? Set SMIC_CACHE_DIR (or "
                           "cache=) to a writable folder") from None
    what = _announce_build(spec, record, root)
    try:
        b = _build(spec, key, record, tmp, jobs or min(4, os.cpu_count() or 1),
                   _reusable_objects(root, spec.name))
        (tmp / "build.json").write_text(json.dumps(b, indent=1) + "\n")
        _cache_trust.private_mode(tmp)
        os.replace(tmp, entry)
    except BaseException as exc:
        failed_log = tmp / "compile.log"
        kept = None
        if failed_log.exists():  # keep the compiler's output of a failed build
            kept = root / "logs" / f"{entry.name}.log"
            kept.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(failed_log), kept)
        shutil.rmtree(tmp, ignore_errors=True)
        if kept is not None and isinstance(exc, CompileError):
            raise CompileError(f"{exc}\n(full compiler output: {kept})") from None
        if isinstance(exc, OSError):  # disk full, or the cache removed under the build
            raise CompileError(f"model {spec.name}: writing the cache entry {entry} failed: "
                               f"{exc}") from None
        raise
    log.info("smic: compiled %s (variant groups %s) in %.2f s into %s", spec.name,
             ", ".join(b["variants"]), b["seconds"]["total"], entry)
    print(f"smic: compiled {what} in {b['seconds']['total']:.1f} s (cached: {entry})",
          file=sys.stderr, flush=True)
    with open(root / "builds.log", "a") as fh:  # one line per build (audit, tests)
        fh.write(f"{b['created']} {spec.name} {key} {b['seconds']['total']:.3f}s "
                 f"pid={os.getpid()}\n")
    lib = _valid(entry, key)
    if lib is None:
        raise CompileError(f"model {spec.name}: the fresh build in {entry} does not "
                           "verify (disk full or concurrent deletion?)")
    return lib


def ensure_functions(model: str, names, cache: str | os.PathLike | None = None) -> Model:
    """Make the registered model ``model`` hold the generated functions ``names``: compile the
    variant groups they belong to if its library lacks them (a superset build, logged at INFO,
    cached under its own key), and return the model that holds them (also what
    ``get_model(model)`` returns from now on).

    Raises
    ------
    CompileError
        A built-in without the function, or a name that no variant group of the model has.
    """
    from .models import get_model

    m = get_model(model)
    missing = [n for n in names if n not in m.functions]
    if not missing:
        return m
    groups = m.manifest.get("variants", {}).get("groups", {})
    need = {g for n in missing for g, fns in groups.items() if n in fns}
    lacking = [n for n in missing if not any(n in fns for fns in groups.values())]
    if m.builtin or lacking:
        raise CompileError(f"model {model}: no generated function {', '.join(lacking or missing)}"
                           f" (it has: {', '.join(m.functions)})")
    held = m.manifest["variants"]["built"]
    log.info("smic: model %s: compiling the variant group(s) %s for %s (first use)", model,
             ", ".join(sorted(need)), ", ".join(missing))
    out = compile_model(m.spec, cache=cache, lanes=bool(m.manifest["lanes"]["widths"]),
                        variants=[*held, *need])
    still = [n for n in missing if n not in out.functions]
    if still:  # never hand out a model that lacks what the run will call
        raise CompileError(f"model {model}: the build of variant group(s) "
                           f"{', '.join(sorted(need))} lacks {', '.join(still)} ({out.library})")
    return out


def is_cached(spec, cache: str | os.PathLike | None = None, lanes: bool = False,
              variants=None) -> bool:
    """True if :func:`compile_model` (with ``lanes`` and ``variants``) would load ``spec`` from
    the cache without building it."""
    spec = _as_spec(spec)
    root = Path(cache).expanduser() if cache is not None else cache_dir()
    found = _find_cached(root, spec, lanes,
                         _groups(DEFAULT_GROUPS if variants is None else variants))
    if found is None or _cache_trust.root_problem(root):
        return False
    lib = _valid(*found)
    return lib is not None and _cache_trust.entry_problem(found[0], lib) is None


def _builtins() -> list[str]:
    return [n for n in _core.list_models() if _core.is_builtin_model(n)]

