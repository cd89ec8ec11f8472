"""The compile cache's trust model and its faults (issue 22, docs/cache.md): who may have
written a cached library before it is loaded, what it must be after, what the key covers, and
clean errors for races, leftovers, read-only or misplaced caches and corrupt records."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest

import smic
from smic import _core
from smic import compile as smic_compile
from smic.cli import main
from smic.compile import CompileError

from test_compile import TINY

NOBODY = 65534  # another owner (the tests run as root, which may chown)
pytestmark = pytest.mark.skipif(os.geteuid() != 0, reason="chown to another uid needs root")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One build of ``tiny`` (and of ``tiny2``, the same robot under another name), copied
    into each test's cache by :func:`_seed`."""
    root = tmp_path_factory.mktemp("trust-cache")
    spec = tmp_path_factory.mktemp("trust-spec") / "tiny.toml"
    spec.write_text(TINY)
    smic.compile_model(spec, cache=root)
    other = spec.with_name("tiny2.toml")
    other.write_text(TINY.replace('name = "tiny"', 'name = "tiny2"'))
    smic.compile_model(other, cache=root)
    entries = {e.name: e.path for e in smic.cache_entries(root)}
    return spec, entries["tiny"], entries["tiny2"]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    for var in ("SMIC_CACHE_TRUSTED_UIDS", "SMIC_CACHE_TRUST_SHARED"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("SMIC_CACHE_DIR", str(d))
    return d


def _seed(cache: Path, src: Path) -> Path:
    """Copy the built entry ``src`` into ``cache``; return the copy."""
    (cache / "models").mkdir(parents=True, exist_ok=True)
    return Path(shutil.copytree(src, cache / "models" / src.name))


def _builds(cache: Path) -> int:
    f = cache / "builds.log"
    return len(f.read_text().splitlines()) if f.exists() else 0


def _library(entry: Path) -> Path:
    return entry / json.loads((entry / "build.json").read_text())["library"]


def _rewrite(entry: Path, **fields) -> None:
    b = json.loads((entry / "build.json").read_text())
    b.update(fields)
    (entry / "build.json").write_text(json.dumps(b))


def _chown_tree(path: Path, uid: int) -> None:
    for p in [path, *path.rglob("*")]:
        os.chown(p, uid, -1)


# --- trust before dlopen -----------------------------------------------------------------------

def test_an_entry_of_another_owner_is_refused_unless_trusted(cache, built, monkeypatch):
    spec, entry, _ = built
    mine = _seed(cache, entry)
    _chown_tree(mine, NOBODY)
    with pytest.raises(CompileError) as err:
        smic.compile_model(spec)
    msg = str(err.value)
    assert str(mine) in msg and f"uid {NOBODY}" in msg and "mode" in msg
    assert "SMIC_CACHE_TRUSTED_UIDS" in msg and "smic cache clear --model tiny" in msg
    assert not smic_compile.is_cached(spec)
    monkeypatch.setenv("SMIC_CACHE_TRUSTED_UIDS", str(NOBODY))
    assert smic.compile_model(spec).name == "tiny" and _builds(cache) == 0
    monkeypatch.delenv("SMIC_CACHE_TRUSTED_UIDS")
    smic.compile_model(spec, force=True)  # the documented way out: rebuilt as our own
    assert _builds(cache) == 1 and mine.stat().st_uid == os.geteuid()


def test_a_writable_library_or_cache_root_is_refused_unless_shared(cache, built, monkeypatch):
    spec, entry, _ = built
    lib = _library(_seed(cache, entry))
    lib.chmod(0o777)
    with pytest.raises(CompileError, match=r"writable by its group or by others.*0o777"):
        smic.compile_model(spec)
    monkeypatch.setenv("SMIC_CACHE_TRUST_SHARED", "1")
    assert smic.compile_model(spec).name == "tiny" and _builds(cache) == 0
    monkeypatch.delenv("SMIC_CACHE_TRUST_SHARED")
    lib.chmod(0o755)
    os.chown(cache, NOBODY, -1)
    with pytest.raises(CompileError, match=rf"model cache {cache} is not trusted:.*uid {NOBODY}"):
        smic.compile_model(spec)
    monkeypatch.setenv("SMIC_CACHE_TRUST_SHARED", "maybe")
    with pytest.raises(smic.ConfigError, match="SMIC_CACHE_TRUST_SHARED = 'maybe'"):
        smic.compile_model(spec)


def test_a_planted_library_never_runs_its_constructor(cache, built, tmp_path):
    spec, entry, _ = built
    mine = _seed(cache, entry)
    marker = tmp_path / "constructor-ran"
    src = tmp_path / "evil.c"
    src.write_text(f'#include <stdio.h>\n__attribute__((constructor)) static void run(void) '
                   f'{{ FILE* f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
    lib = _library(mine)
    lib.unlink()
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    _rewrite(mine, library_sha256=smic_compile._sha256(lib))
    _chown_tree(mine, NOBODY)
    with pytest.raises(CompileError, match="refusing to load"):
        smic.compile_model(spec)
    assert not marker.exists()


def test_library_must_be_a_plain_file_name_in_its_entry(cache, built, tmp_path):
    spec, entry, _ = built
    mine = _seed(cache, entry)
    outside = tmp_path / "outside.so"
    shutil.copyfile(_library(mine), outside)
    _rewrite(mine, library=str(outside))  # the right SHA-256, outside the cache
    assert [e.ok for e in smic.cache_entries()] == [False]
    smic.compile_model(spec)
    assert _builds(cache) == 1  # treated as corrupted: rebuilt, the outside file not loaded
    _rewrite(mine, library="../" + mine.name + "/" + _library(mine).name)
    assert [e.ok for e in smic.cache_entries()] == [False]


# --- after loading: the library is the requested model and build ------------------------------

def test_a_library_of_another_model_or_build_is_refused_and_rebuilt(cache, built):
    spec, entry, other = built
    mine = _seed(cache, entry)
    lib = _library(mine)
    shutil.copyfile(_library(other), lib)  # tiny2's library, its SHA written into build.json
    _rewrite(mine, library_sha256=smic_compile._sha256(lib))
    m = smic.compile_model(spec)
    assert m.name == "tiny" and _builds(cache) == 1
    # the same model, another build (another default): its key is not this entry's
    d = smic.ModelSpec.from_toml(spec).to_dict()
    d["parameters"][0]["default"] = 2.5
    smic.compile_model(d)
    assert _builds(cache) == 2
    planted = smic.cache_entries()[-1].path
    shutil.copyfile(_library(planted), _library(mine))
    _rewrite(mine, library_sha256=smic_compile._sha256(_library(mine)))
    assert smic.compile_model(spec).parameters["m_b"] == 2.0 and _builds(cache) == 3
    with pytest.raises(_core.LibraryMismatch, match="holds model 'tiny', not the requested"):
        _core.load_model_library(str(_library(planted)), "tiny3", "")


def test_build_json_claiming_groups_the_library_lacks_is_rebuilt(cache, built):
    spec, entry, _ = built
    mine = _seed(cache, entry)
    b = json.loads((mine / "build.json").read_text())
    record = {**b["record"], "variants": list(smic_compile.VARIANT_GROUPS)}
    # a consistent record (its key is its hash, as build_key's), the library unchanged
    key = hashlib.sha256(json.dumps(record, sort_keys=True, separators=(",", ":"))
                         .encode()).hexdigest()
    forged = mine.with_name(f"tiny-{key[:16]}")
    mine.rename(forged)
    _rewrite(forged, key=key, record=record, variants=record["variants"])
    m = smic.compile_model(spec, variants="all")
    groups = m.manifest["variants"]["groups"]
    assert all(f in m.functions for fns in groups.values() for f in fns)
    assert _builds(cache) == 1


# --- the key -----------------------------------------------------------------------------------

def test_the_key_covers_the_compiler_environment(built, monkeypatch, tmp_path):
    spec = smic.ModelSpec.from_toml(built[0])
    for var in ("CPATH", "C_INCLUDE_PATH", "GCC_EXEC_PREFIX", "COMPILER_PATH", "LIBRARY_PATH"):
        monkeypatch.delenv(var, raising=False)
    plain, rec = smic_compile.build_key(spec)
    assert "compiler_env" not in rec  # unset: the keys stay as they were
    keys = {plain}
    for var in ("CPATH", "C_INCLUDE_PATH"):
        monkeypatch.setenv(var, str(tmp_path))
        keys.add(smic_compile.build_key(spec)[0])
        monkeypatch.delenv(var)
    assert len(keys) == 3
    fake = tmp_path / "fakecc"  # the same gcc, another --version: another key
    fake.write_text('#!/bin/sh\n[ "$1" = --version ] && { echo "fakecc 9.9"; exit 0; }\n'
                    'exec cc "$@"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    assert smic_compile.build_key(spec)[0] not in keys


def test_the_key_covers_every_file_of_the_code_generator(built, monkeypatch, tmp_path):
    spec = smic.ModelSpec.from_toml(built[0])
    a, b = tmp_path / "a", tmp_path / "b"
    shutil.copytree(smic_compile._codegen_dir(), a, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(a, b)
    keys = []
    for root in (a, b):
        monkeypatch.setattr(smic_compile, "_codegen_dir", lambda root=root: root)
        keys.append(smic_compile.build_key(spec)[0])
    assert keys[0] == keys[1]  # the same files: the same key (the path does not count)
    templates = sorted(p for p in b.rglob("*") if p.is_file() and p.suffix not in (".py", ".h"))
    assert templates
    templates[0].write_text(templates[0].read_text() + "\n")
    smic_compile._codegen_fingerprint.cache_clear()  # read once per process and folder
    assert smic_compile.build_key(spec)[0] != keys[0]


# --- races and faults --------------------------------------------------------------------------

def test_a_clear_waits_for_a_load_in_progress(cache, built, monkeypatch):
    spec, entry, _ = built
    _seed(cache, entry)
    real, cleared = _core.load_model_library, []

    def slow_load(path, *args):  # a `smic cache clear` starts while the library is opened
        t = threading.Thread(target=lambda: cleared.append(smic.clear_cache(root=cache)))
        t.start()
        time.sleep(0.3)
        slow_load.thread = t
        return real(path, *args)

    monkeypatch.setattr(_core, "load_model_library", slow_load)
    m = smic.compile_model(spec)
    slow_load.thread.join(30)
    assert m.name == "tiny" and cleared == [1] and smic.cache_entries() == []


def test_cache_entries_survive_files_vanishing_meanwhile(cache, built, monkeypatch):
    _, entry, _ = built
    gone = _seed(cache, entry) / "obj" / "vanishing.o"
    gone.write_bytes(b"x")
    is_file = Path.is_file

    def racing_is_file(self):  # removed by a concurrent clear right after this test
        result = is_file(self)
        if self == gone:
            self.unlink(missing_ok=True)
        return result

    monkeypatch.setattr(Path, "is_file", racing_is_file)
    assert [e.ok for e in smic.cache_entries()] == [True]


def test_a_killed_compiles_temporary_is_removed(cache, built):
    spec, entry, _ = built
    _seed(cache, entry)
    stale = cache / "models" / "tiny2-0123456789abcdef.tmp-999999-abcdef"
    (stale / "obj").mkdir(parents=True)
    live = cache / "models" / "tiny-fedcba9876543210.tmp-1-abcdef"
    live.mkdir()
    with smic_compile._locked(cache / "models" / "tiny-fedcba9876543210.lock"):
        d = smic.ModelSpec.from_toml(spec).to_dict()
        d["doc"] = "another build: a miss"
        smic.compile_model(d)
        assert not stale.exists() and live.exists()  # its build holds the lock: running
    stale.mkdir()
    assert smic.clear_cache() == 2 and not stale.exists() and not live.exists()


def test_a_read_only_cache_loads_hits_and_refuses_misses_cleanly(cache, built):
    spec, entry, _ = built
    _seed(cache, entry)
    if subprocess.run(["chattr", "+i", str(cache / "models"), str(cache)],
                      capture_output=True).returncode != 0:
        pytest.skip("chattr +i (a read-only folder for root) is not supported here")
    try:
        assert smic.compile_model(spec).name == "tiny"  # a hit needs no write
        d = smic.ModelSpec.from_toml(spec).to_dict()
        d["doc"] = "a miss"
        with pytest.raises(CompileError, match="read-only cache.*SMIC_CACHE_DIR"):
            smic.compile_model(d)
    finally:
        subprocess.run(["chattr", "-i", str(cache / "models"), str(cache)], check=True)


def test_a_cache_path_that_is_a_file_or_an_unwritable_home(built, tmp_path, monkeypatch):
    spec = built[0]
    f = tmp_path / "a-file"
    f.write_text("")
    with pytest.raises(CompileError, match=rf"{f} is a file, not a folder"):
        smic.compile_model(spec, cache=f)
    for var in ("SMIC_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", "/sys")  # not writable, even by root
    with pytest.raises(CompileError, match=r"cannot be created.*SMIC_CACHE_DIR.*HOME"):
        smic.compile_model(spec)


@pytest.mark.parametrize("text", ["1", "[]", '{"key": 5, "seconds": "x"}', '{"name": "tin'])
def test_a_corrupt_build_json_is_rebuilt(cache, built, text, capsys):
    spec, entry, _ = built
    mine = _seed(cache, entry)
    (mine / "build.json").write_text(text)
    assert [e.ok for e in smic.cache_entries()] == [False]
    assert smic.compile_model(spec).name == "tiny" and _builds(cache) == 1
    assert main(["cache", "list"]) == 0
    assert "tiny" in capsys.readouterr().out


def test_cache_list_shows_the_variant_groups_of_each_build(cache, built, capsys):
    _, entry, _ = built
    _seed(cache, entry)
    assert main(["cache", "list"]) == 0
    out = capsys.readouterr().out
    assert f"[{','.join(smic_compile.DEFAULT_GROUPS)}]" in out
