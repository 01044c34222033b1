"""What every layer that writes files shares: output folders checked and locked for a run,
and files that appear whole or not at all, with the user's umask.

- `writable_dir(path)`: create the folder and prove it takes files, with a message that says
  why not (permissions, a read-only or special file system, a symlink loop).
- `FolderLock(folder)`: an advisory lock (flock) on `folder/.heli_mj.lock` for the length of a
  run; a second run into the same folder is refused in one line naming the holder's pid. The
  kernel drops the lock when its process dies, even by SIGKILL.
- `writing(path)`: an OSError while writing becomes a one-line SinkError naming the file.
- `write_atomic(path, text)` and `atomic_output(path)`: write beside the target, then rename
  over it, so a reader (or an interrupted run) never sees half a file; the file gets the mode a
  plain `open()` would give (0666 minus the umask, 0644 by default), not mkstemp's 0600.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path

from heli_mj.errors import HeliMjError, SinkError

LOCK_NAME = ".heli_mj.lock"


def umask() -> int:
    """The process's umask, read without changing it where /proc allows."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _why(e: OSError, exists: bool) -> str:
    """A reason a user can act on (the bare strerror misleads on /proc, loops and the like)."""
    if e.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if e.errno == errno.EROFS:
        return "read-only file system"
    if e.errno == errno.ENOSPC:
        return "no space left on the device"
    if e.errno == errno.EDQUOT:
        return "disk quota exceeded"
    if e.errno == errno.ELOOP:
        return "a symlink loop"
    if e.errno == errno.ENOENT and exists:
        return "it does not accept new files (a special file system such as /proc?)"
    if e.errno in (errno.EEXIST, errno.ENOTDIR):
        return "a part of the path is a file, a broken symlink or a symlink loop"
    return e.strerror or str(e)


def writable_dir(path: str | os.PathLike) -> Path:
    """Create the output folder and prove it is writable before anything is simulated."""
    path = Path(path)
    if path.is_symlink() and not path.exists():
        raise SinkError(f"output folder {path} is a broken symlink or a symlink loop")
    if path.exists() and not path.is_dir():
        raise SinkError(f"output folder {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SinkError(f"output folder {path} cannot be created: {_why(e, False)}") from None
    probe = path / f".heli_mj_write_test_{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise SinkError(f"output folder {path} is not writable: {_why(e, True)}") from None
    return path


class FolderLock:
    """Hold `folder/.heli_mj.lock` (flock, exclusive, non-blocking) while a run writes there."""

    def __init__(self, folder: str | os.PathLike, what: str = "heli-mj run"):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        # SIGINT/SIGTERM held back while the lock file is created and claimed: a signal in
        # between would otherwise leave the file behind with no one to remove it
        blocked = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
        try:
            return self._acquire()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def _acquire(self) -> FolderLock:
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as e:
                raise SinkError(f"output folder {self.folder} cannot be locked: "
                                f"{_why(e, True)}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = _read_pid(fd)
                os.close(fd)
                raise SinkError(
                    f"output folder {self.folder} is in use by another {self.what}"
                    + (f" (pid {holder})" if holder else "")
                    + "; wait for it to end or choose another folder") from None
            try:  # the previous holder may have removed the file between our open and flock
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self._fd = fd
                return self
            os.close(fd)
        raise SinkError(f"output folder {self.folder} cannot be locked (lock file keeps changing)")

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)  # while still holding it: a waiting run then retries
        os.close(fd)

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _read_pid(fd: int) -> str:
    try:
        return os.pread(fd, 32, 0).decode(errors="replace").strip()
    except OSError:
        return ""


def locked_folders(paths) -> contextlib.ExitStack:
    """An ExitStack holding a FolderLock on each distinct folder of `paths` (files)."""
    stack = contextlib.ExitStack()
    try:
        for d in sorted({Path(p).resolve().parent for p in paths}):
            stack.enter_context(FolderLock(d))
    except BaseException:
        stack.close()
        raise
    return stack


@contextlib.contextmanager
def writing(path: str | os.PathLike, what: str = "file") -> Iterator[None]:
    """Turn an OSError while writing `path` into a one-line SinkError naming the file."""
    try:
        yield
    except OSError as e:
        raise SinkError(f"writing {what} {path} failed: {_why(e, True)}",
                        files=[Path(path)]) from None


def _chmod_default(fd: int) -> None:
    os.fchmod(fd, 0o666 & ~umask())


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Write `text` to a temporary file beside `path`, then rename it over `path`."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        _chmod_default(fd)
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside `path` (same suffix) to write to; renamed over `path` when the
    block ends without an exception, removed otherwise."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    tmp_path = Path(tmp)
    try:
        _chmod_default(fd)
        os.close(fd)
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def read_small_file(path: Path, what: str, error: type[HeliMjError]) -> bytes:
    """The bytes of `path` (a file the user named, e.g. "scenario file"); a missing file, a
    folder or an unreadable one is one `error` naming `what` and the path."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise error(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise error(f"{what} {path} is a directory") from None
    except OSError as e:
        raise error(f"{what} {path} cannot be read: {e.strerror}") from None
