"""The operating system's refusals (a full disk, a read-only or unwritable folder) as one line
naming the path and the cause, status 1, and no partial file left behind."""
import errno
import os
import subprocess
import sys

import pytest
from click.testing import CliRunner

from pinbal import files
from pinbal.cli import _command
from pinbal.errors import FileSystemError
from pinbal.files import atomic_write


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 64 kB tmpfs (mounting needs root, as in CI here; skipped elsewhere)."""
    folder = tmp_path / "small"
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_a_full_disk_is_one_line_status_1_and_no_partial_file(small_tmpfs):
    (small_tmpfs / "filler").write_bytes(b"\0" * 60_000)
    out = small_tmpfs / "run"
    result = subprocess.run([sys.executable, "-m", "pinbal.cli", "lqr", "--body", "one_link", "--push", "2.5",
                             "--horizon", "1", "--quiet", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert result.stderr.splitlines() == [f"pinbal: error: cannot write {out / 'trajectory.npz'}: "
                                          "No space left on device"]
    assert list(out.iterdir()) == []  # the temporary file deleted


def test_atomic_write_names_the_path_and_the_cause_and_leaves_nothing(tmp_path):
    def fail(tmp):
        tmp.write_text("half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))

    with pytest.raises(FileSystemError, match=r"cannot write .*x\.json: No space left on device$"):
        atomic_write(tmp_path / "x.json", fail)
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_folder_names_the_folder_that_refused(tmp_path, monkeypatch):
    def refuse(self, *args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))

    monkeypatch.setattr(files.Path, "mkdir", refuse)
    with pytest.raises(FileSystemError) as caught:
        atomic_write(tmp_path / "deep" / "x.json", lambda tmp: tmp.write_text("{}"))
    assert str(caught.value) == f"cannot write {tmp_path / 'deep' / 'x.json'}: Permission denied ({tmp_path / 'deep'})"


def test_the_command_line_prints_an_os_error_in_one_line(monkeypatch, capsys):
    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), "/cache/pinbal/x")

    monkeypatch.setattr(sys, "argv", ["pinbal", "template"])
    monkeypatch.setattr("pinbal.model.body.template_urdf", read_only)
    with pytest.raises(SystemExit) as exit_status:
        _command()
    assert exit_status.value.code == 1
    assert capsys.readouterr().err == "pinbal: error: /cache/pinbal/x: Read-only file system\n"


def test_a_full_disk_under_the_summary_is_one_error_naming_it(tmp_path, monkeypatch):
    def no_space(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.os, "replace", no_space)
    from pinbal.cli import cli

    result = CliRunner().invoke(cli, ["lqr", "--body", "one_link", "--push", "2.5", "--horizon", "1", "--quiet",
                                      "--json", str(tmp_path / "s.json")], standalone_mode=False)
    assert isinstance(result.exception, FileSystemError)
    assert str(result.exception) == f"cannot write {tmp_path / 's.json'}: No space left on device"
    assert list(tmp_path.iterdir()) == []
