"""The FMU cache runs only what it built: each FMU's SHA-256 is recorded at its build and
checked at every use; a cut short or changed FMU is built again, one that another user owns
or could write is refused in one line; a build killed with SIGKILL leaves no work directory
that the next build does not remove."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from cmmg_fmu.cosim import fmu_cache


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An own cache with the bladder FMU built in it."""
    monkeypatch.setenv("CMMG_FMU_CACHE", str(tmp_path / "cache"))
    path = fmu_cache.fmu("bladder")
    return path


def test_a_build_records_the_fmus_hash(cache):
    import hashlib

    recorded = cache.with_name(cache.name + ".sha256").read_text().strip()
    assert recorded == hashlib.sha256(cache.read_bytes()).hexdigest()
    assert fmu_cache.fmu("bladder") == cache  # used as it is, not built again


def test_a_truncated_cached_fmu_is_built_again(cache, capsys):
    """It gave a BadZipFile traceback and was never rebuilt."""
    good = cache.read_bytes()
    cache.write_bytes(good[: len(good) // 2])
    assert fmu_cache.fmu("bladder") == cache
    assert "building CMMGBladder.fmu again: its content is not what was built" in (
        capsys.readouterr().err
    )
    import zipfile

    assert zipfile.ZipFile(cache).testzip() is None  # a whole FMU again


def test_an_fmu_planted_without_a_hash_is_built_again(cache, capsys):
    cache.with_name(cache.name + ".sha256").unlink()
    cache.write_bytes(b"PK\x03\x04 not the FMU this program built")
    assert fmu_cache.fmu("bladder") == cache
    assert "no hash was recorded when it was built" in capsys.readouterr().err
    assert fmu_cache._why_rebuild(cache) is None


def test_an_fmu_another_user_owns_is_refused(cache):
    if os.getuid() != 0:
        pytest.skip("giving a file to another user needs root")
    os.chown(cache, 12345, -1)
    with pytest.raises(fmu_cache.FMUCacheError) as err:
        fmu_cache.fmu("bladder")
    assert str(err.value) == (
        f"{cache} in the FMU cache belongs to uid 12345, not to you; cmmg runs only FMUs it "
        "built for you: set CMMG_FMU_CACHE to a directory of your own"
    )


@pytest.mark.parametrize("which", ["fmu", "hash", "directory"])
def test_a_cache_others_can_write_is_refused(cache, which):
    path = {
        "fmu": cache,
        "hash": cache.with_name(cache.name + ".sha256"),
        "directory": cache.parent,
    }[which]
    path.chmod(path.stat().st_mode | 0o002)
    with pytest.raises(fmu_cache.FMUCacheError, match="is writable by others"):
        fmu_cache.fmu("bladder")


def test_a_killed_builds_work_directory_is_removed_by_the_next_build(tmp_path):
    from fmu_build import build_fmu
    from fmu_build.build import WORK_PREFIX

    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True, check=True).stdout)  # fmt: skip
    left = Path(tempfile.mkdtemp(prefix=f"{WORK_PREFIX}{dead}-"))
    users = Path(tempfile.gettempdir()) / f"{WORK_PREFIX}{dead}-mine"  # not the pattern
    users.mkdir(exist_ok=True)
    try:
        build_fmu(tmp_path, "linear_urethra")
        assert not left.exists()
        assert users.exists()
    finally:
        users.rmdir()
