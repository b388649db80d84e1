"""Files written whole or not at all: ``atomic_write`` (never a partial file), ``write_json``,
``remove_partial_files``.

Light on purpose: nothing here imports Pinocchio (``pinbal.viz.server`` uses ``atomic_write``).
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Callable

from pinbal.errors import FileSystemError

PARTIAL = ".partial-"  # atomic_write's temporary files are named .<name>.partial-<random><suffix>


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, then rename: never a partial file.

    A process killed mid-write (SIGKILL, or a pool worker stopped by SIGTERM) leaves its temporary
    file behind; readers open results by name, never these, and ``remove_partial_files`` deletes them.
    An OSError (a full disk, an unwritable folder) is a FileSystemError naming ``path``, the
    temporary file deleted.
    """
    path = Path(path)
    temporary = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}{PARTIAL}", suffix=path.suffix)
        os.close(handle)
        write(Path(temporary))
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp's 0600 would ignore the user's umask
        os.replace(temporary, path)
    except OSError as error:
        where = f" ({error.filename})" if error.filename and str(error.filename) not in (str(path), temporary) else ""
        raise FileSystemError(f"cannot write {path}: {error.strerror or error}{where}") from error
    finally:
        if temporary is not None and os.path.exists(temporary):
            os.unlink(temporary)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def remove_partial_files(folder: Path) -> None:
    """Delete the temporary files that writers killed inside ``atomic_write`` left under folder."""
    for path in Path(folder).rglob(f".*{PARTIAL}*"):
        path.unlink(missing_ok=True)


def write_json(path: Path, data: dict) -> None:
    """``data`` as indented JSON, written atomically."""
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(data, indent=2) + "\n"))
