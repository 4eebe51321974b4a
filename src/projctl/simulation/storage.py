"""Writing a run's files so that no file is ever half-written and a folder never mixes two runs.

Every file is written under a temporary name in its folder and renamed into place
(``os.replace`` is atomic on one file system), so a failed write (a full disk, a killed
process) leaves the previous complete file or none, never a truncated one that still
loads. :func:`prepare_folder` removes the previous run's files before a run writes its own.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import InputError


def prepare_folder(folder: str | Path, previous: Iterable[str]) -> Path:
    """Make ``folder`` (and its parents) and remove the files a previous run left there.

    Raises:
        InputError: ``folder`` names a file, or cannot be created or written.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"the output folder {folder} is a file: name a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name in previous:
            target = folder / name
            if target.is_file():
                target.unlink()
        probe = tempfile.NamedTemporaryFile(dir=folder, prefix=".projctl-", delete=True)
        probe.close()
    except OSError as exc:
        raise InputError(f"cannot write into the output folder {folder}: {exc.strerror or exc}") from exc
    return folder


def write_atomic(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary file is removed when ``write`` fails; the exception propagates.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`write_atomic` for a text file."""
    return write_atomic(path, lambda tmp: tmp.write_text(text))
