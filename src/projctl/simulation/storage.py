"""Writing a run's files so that no file is ever half-written and a folder never mixes two runs.

* Every file is written under a temporary name in its folder (``.projctl-tmp-*``) and renamed
  into place (``os.replace`` is atomic on one file system), so a failed write (a full disk, a
  killed process) leaves the previous complete file or none, never a truncated one that still
  loads. Files get the mode the umask gives (``0o666 & ~umask``), as ``open`` would.
* :func:`prepare_folder` takes the folder for one run: an exclusive lock on
  ``FOLDER/.projctl.lock`` (``flock``: the system drops it when the process ends, even on
  kill -9), then the removal of the previous run's files and of the temporaries a killed run
  left. A second run into a folder that is in use is refused, in one line.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import InputError

try:  # POSIX; elsewhere the folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

TEMPORARY = ".projctl-tmp-"
"""The prefix of every temporary file a write makes beside its target."""
LOCK = ".projctl.lock"


class RunFolder(os.PathLike):
    """An output folder held by one run: ``path``, and the lock that keeps other runs out
    until :meth:`release`, the end of a ``with`` block, or the object's end (with the
    process). Behaves as the folder's path (``folder / "log.npz"``, ``str(folder)``)."""

    def __init__(self, path: Path, lock_file) -> None:
        self.path = path
        self._lock_file = lock_file

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def __fspath__(self) -> str:
        return str(self.path)

    def __str__(self) -> str:
        return str(self.path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    def release(self) -> None:
        """Let other runs into the folder."""
        if self._lock_file is not None:
            self._lock_file.close()  # (closing drops the flock)
            self._lock_file = None

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:
        self.release()


def lock_folder(folder: str | Path) -> RunFolder:
    """Hold ``folder`` (made if absent) for this run: an exclusive lock, refused at once when
    another run holds it.

    Raises:
        InputError: another run writes into the folder, or it cannot be created or written.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"the output folder {folder} is a file: name a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle = open(folder / LOCK, "a+")  # noqa: SIM115 (held for the run)
    except OSError as exc:
        raise InputError(f"cannot write into the output folder {folder}: {exc.strerror or exc}") from exc
    if fcntl is not None:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            owner = handle.read().strip()
            handle.close()
            raise InputError(f"the output folder {folder} is in use by another projctl run"
                             f"{f' (pid {owner})' if owner else ''}: wait for it to end, or choose another folder")
        handle.seek(0)
        handle.truncate()
        handle.write(str(os.getpid()))
        handle.flush()
    return RunFolder(folder, handle)


def prepare_folder(folder: str | Path, previous: Iterable[str]) -> RunFolder:
    """Hold ``folder`` for this run (:func:`lock_folder`), then remove the files a previous
    run left there: those named in ``previous``, and the temporaries of a killed write.

    Raises:
        InputError: the folder is in use by another run, names a file, or cannot be created
            or written.
    """
    held = lock_folder(folder)
    path = held.path
    try:
        for name in previous:
            target = path / name
            if target.is_file():
                target.unlink()
        clean_temporaries(path)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=TEMPORARY, delete=True)
        probe.close()
    except OSError as exc:
        held.release()
        raise InputError(f"cannot write into the output folder {path}: {exc.strerror or exc}") from exc
    return held


def clean_temporaries(folder: str | Path) -> int:
    """Remove the temporaries a killed write left in ``folder`` (call it holding the folder's
    lock, so that no live write's temporary goes); returns how many."""
    removed = 0
    for tmp in Path(folder).glob(f"{TEMPORARY}*"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)
            removed += 1
    return removed


def _file_mode() -> int:
    """0o666 less the process's umask: the mode ``open`` gives a new file."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # (no other way to read it: set it back at once)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomic(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary file is removed when ``write`` fails; the exception propagates.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f"{TEMPORARY}{path.stem}-", suffix=path.suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, _file_mode())  # (mkstemp makes 0600 whatever the umask)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`write_atomic` for a text file."""
    return write_atomic(path, lambda tmp: tmp.write_text(text))
