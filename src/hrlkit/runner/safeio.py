"""Safe file writing in a run directory: atomic, durable, and never through a symbolic link.

Every file hrlkit writes goes through :func:`write_stream` (or :func:`write_bytes`,
:func:`write_text`, :func:`write_json`, :func:`save_figure`):

- the directories from ``root`` down to the file are opened one component at a time with
  ``O_NOFOLLOW``: a component that is a symbolic link (or not a directory) is refused with a
  one-line :class:`~hrlkit.errors.StorageError`, so a planted ``figures → /home/you`` cannot
  redirect a write; ``root`` itself is the user's choice and may be a link;
- the data goes to a new temporary file (``O_EXCL | O_NOFOLLOW``) in that same real directory,
  is fsynced, and is renamed over the target with ``os.replace``; a link at the target's name is
  replaced, never followed; then the directory is fsynced, so a power loss leaves the old file
  or the new one, never a partial or empty one;
- permissions are ``0666`` less the umask, like any file the user creates;
- a full disk or a quota is a one-line StorageError naming the file.

Every JSON file is strict JSON (:func:`dumps_json`): a NaN or ±inf, which most JSON parsers
reject, is a one-line ValueError naming where it is; callers turn the statistics that could
not be computed into ``null`` first (:func:`hrlkit.stats.null_non_finite`).
:func:`remove_tree` deletes a directory below ``root`` without following links.

``root=None`` protects only the final name (the parent is taken as given). Temporary files are
named ``.<name>.<random>.tmp``; :func:`remove_stale_temporaries` deletes those a killed process
left behind. :func:`check_tree` refuses a run directory holding any link or special file
(FIFO, device), so that readers, which open files by path, read the run's own files only.
Needs POSIX (``dir_fd``, ``O_NOFOLLOW``).
"""

from __future__ import annotations

import errno
import io
import json
import math
import os
import re
import secrets
import shutil
import stat
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Any

from hrlkit.errors import StorageError

_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC
_TMP = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp$")
_FULL = (errno.ENOSPC, errno.EDQUOT)


def _relative_parts(path: Path, root: Path) -> tuple[str, ...]:
    try:
        parts = path.absolute().relative_to(root.absolute()).parts
    except ValueError:
        raise StorageError(f"{path} is outside the run directory {root}; not written") from None
    if not parts or any(p in ("..", ".") for p in parts):
        raise StorageError(f"{path}: a path inside {root} without '..' is needed; not written")
    return parts


def _fail(exc: OSError, path: Path, verb: str) -> StorageError:
    if exc.errno in _FULL:
        return StorageError(f"no space left on the device to {verb} {path}; free some space")
    return StorageError(f"cannot {verb} {path}: {exc.strerror or type(exc).__name__}")


@contextmanager
def _open_dir(root: Path, parts: tuple[str, ...], create: bool) -> Iterator[int]:
    """A file descriptor of ``root/parts...``, each component opened without following links."""
    if create:
        try:
            os.makedirs(root, exist_ok=True)
        except OSError as exc:
            raise _fail(exc, root, "create") from None
    try:
        fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError as exc:
        raise _fail(exc, root, "open") from None
    where = root
    try:
        for part in parts:
            where = where / part
            if create:
                try:
                    os.mkdir(part, dir_fd=fd)
                except FileExistsError:
                    pass
                except OSError as exc:
                    raise _fail(exc, where, "create") from None
            try:
                child = os.open(part, _DIR_FLAGS, dir_fd=fd)
            except OSError as exc:
                if exc.errno in (errno.ELOOP, errno.ENOTDIR):
                    kind = "a symbolic link" if _is_link(fd, part) else "not a directory"
                    raise StorageError(
                        f"{where} is {kind} inside the run directory {root}; hrlkit never "
                        "writes through links: replace it with a real directory"
                    ) from None
                raise _fail(exc, where, "open") from None
            os.close(fd)
            fd = child
        yield fd
    finally:
        os.close(fd)


def _is_link(dir_fd: int, name: str) -> bool:
    try:
        return stat.S_ISLNK(os.stat(name, dir_fd=dir_fd, follow_symlinks=False).st_mode)
    except OSError:
        return False


def make_dirs(path: Path, *, root: Path) -> None:
    """Create ``path`` (and its parents below ``root``), refusing linked components."""
    with _open_dir(Path(root), _relative_parts(Path(path), Path(root)), create=True):
        pass


def write_stream(path: Path, fill: Callable[[IO[bytes]], Any], *, root: Path | None = None) -> None:
    """Atomically replace ``path`` with what ``fill`` writes to a binary file object."""
    path = Path(path)
    root = path.parent if root is None else Path(root)
    parts = _relative_parts(path, root)
    name = parts[-1]
    with _open_dir(root, parts[:-1], create=True) as dir_fd:
        tmp = f".{name[:200]}.{secrets.token_hex(6)}.tmp"
        try:
            fd = os.open(
                tmp,
                os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC,
                0o666,
                dir_fd=dir_fd,
            )
        except OSError as exc:
            raise _fail(exc, path, "write") from None
        try:
            with os.fdopen(fd, "wb") as f:
                fill(f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
            os.fsync(dir_fd)
        except OSError as exc:
            raise _fail(exc, path, "write") from None
        finally:
            with suppress(FileNotFoundError):
                os.unlink(tmp, dir_fd=dir_fd)


def write_bytes(path: Path, data: bytes, *, root: Path | None = None) -> None:
    """Atomically replace ``path`` with ``data`` (see the module docstring)."""
    write_stream(path, lambda f: f.write(data), root=root)


def write_text(path: Path, text: str, *, root: Path | None = None) -> None:
    """Atomically replace ``path`` with ``text`` in UTF-8."""
    write_bytes(path, text.encode("utf-8"), root=root)


def _plain(value: Any) -> Any:
    """NumPy arrays, scalars and paths as the Python values JSON holds."""
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def _first_non_finite(value: Any, path: str) -> str | None:
    if isinstance(value, dict):
        for key, item in value.items():
            found = _first_non_finite(item, f"{path}.{key}" if path else str(key))
            if found is not None:
                return found
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            found = _first_non_finite(item, f"{path}[{i}]")
            if found is not None:
                return found
    elif isinstance(value, float) and not math.isfinite(value):
        return f"{path or 'the value'} is {value}"
    return None


def plain_json(value: Any) -> Any:
    """``value`` as plain JSON types (dicts, lists, str, int, float, bool, None): NumPy values
    converted, NaN and ±inf kept as floats (for :func:`~hrlkit.stats.null_non_finite` to find)."""
    return json.loads(json.dumps(value, default=_plain))


def dumps_json(value: Any) -> str:
    """Canonical strict JSON (sorted keys, two-space indent, trailing newline); NumPy values
    allowed. A NaN or ±inf anywhere is a one-line ValueError naming the first one's place
    (``data.curve[3] is nan``): strict parsers reject them, so no file holds one."""
    try:
        return json.dumps(value, indent=2, sort_keys=True, default=_plain, allow_nan=False) + "\n"
    except ValueError as exc:
        if "Out of range float" not in str(exc):
            raise
        where = _first_non_finite(plain_json(value), "")
        raise ValueError(
            f"{where}: JSON holds no NaN or infinity; store null for a value that could not "
            "be computed"
        ) from None


def write_json(path: Path, value: Any, *, root: Path | None = None) -> None:
    """Atomically replace ``path`` with ``value`` as strict JSON (:func:`dumps_json`)."""
    write_text(path, dumps_json(value), root=root)


def remove_tree(path: Path, *, root: Path) -> None:
    """Delete the directory ``path`` below ``root`` and all it holds, if it exists, following
    no link: a linked component on the way is a StorageError, a link inside is removed as a
    link (never its target)."""
    parts = _relative_parts(Path(path), Path(root))
    try:
        with _open_dir(Path(root), parts[:-1], create=False) as dir_fd:
            shutil.rmtree(parts[-1], dir_fd=dir_fd)
    except FileNotFoundError:
        return
    except StorageError:
        if not os.path.lexists(path):
            return  # a parent is missing: nothing to remove
        raise
    except OSError as exc:
        raise _fail(exc, Path(path), "remove") from None


def save_figure(fig: Any, path: Path, *, root: Path | None = None, **savefig: Any) -> Path:
    """``fig.savefig`` through :func:`write_stream`; the format is the file's suffix."""
    path = Path(path)
    savefig.setdefault("format", path.suffix.lstrip(".").lower() or None)
    buffer = io.BytesIO()
    fig.savefig(buffer, **savefig)
    write_bytes(path, buffer.getvalue(), root=root)
    return path


def save_png_and_svg(fig: Any, stem: Path, *, root: Path, **savefig: Any) -> list[Path]:
    """``stem.png`` and ``stem.svg`` through :func:`save_figure` (every figure of a run is
    written in both formats), inside the run directory ``root``."""
    return [save_figure(fig, stem.with_name(f"{stem.name}.{ext}"), root=root, **savefig)
            for ext in ("png", "svg")]  # fmt: skip


def remove_stale_temporaries(root: Path) -> int:
    """Delete the temporary files a killed writer left in ``root`` (not following links)."""
    removed = 0
    for directory, dirnames, filenames in os.walk(root):
        for name in filenames:
            if _TMP.match(name):
                Path(directory, name).unlink(missing_ok=True)
                removed += 1
        dirnames[:] = [d for d in dirnames if not Path(directory, d).is_symlink()]
    return removed


def check_tree(root: Path) -> None:
    """A StorageError if anything inside ``root`` is a link or neither a file nor a directory."""
    for directory, dirnames, filenames in os.walk(root):
        for name in [*dirnames, *filenames]:
            path = Path(directory, name)
            mode = path.lstat().st_mode
            if stat.S_ISLNK(mode):
                raise StorageError(
                    f"{path} is a symbolic link; a run directory holds no links (hrlkit neither "
                    "reads nor writes through them): replace it with the file it stands for"
                )
            if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
                raise StorageError(
                    f"{path} is not a regular file or directory; remove it from the run directory"
                )


class RunLock:
    """An exclusive OS lock (``flock``) on a run directory, held for the life of a run.

    The lock file ``DIR/.lock`` holds the holder's pid while it is held and is emptied on
    release. The OS drops the lock when its process dies, however it dies; a later
    :meth:`acquire` that finds a pid in the file has taken over a dead process's lock.
    """

    NAME = ".lock"

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._fd: int | None = None

    def acquire(self) -> int | None:
        """Take the lock; return the pid of a dead holder taken over, or None.

        A StorageError naming the holder's pid if another live process holds it.
        """
        import fcntl

        with _open_dir(self.root, (), create=False) as dir_fd:
            try:
                fd = os.open(
                    self.NAME, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666,
                    dir_fd=dir_fd,
                )  # fmt: skip
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise StorageError(
                        f"{self.root / self.NAME} is a symbolic link; remove it"
                    ) from None
                raise _fail(exc, self.root / self.NAME, "lock") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_pid(fd)
            os.close(fd)
            who = f"pid {holder}" if holder else "a process that is just starting"
            raise StorageError(
                f"{self.root} is in use by another hrlkit process ({who}); wait for it to "
                "finish or stop it, then try again"
            ) from None
        stale = _read_pid(fd)
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            os.fsync(fd)
        except OSError as exc:
            os.close(fd)
            raise _fail(exc, self.root / self.NAME, "lock") from None
        self._fd = fd
        return stale if stale != os.getpid() else None

    def release(self) -> None:
        """Empty the lock file (a clean end) and drop the lock."""
        if self._fd is None:
            return
        with suppress(OSError):  # if this fails, the next holder reports a dead one: harmless
            os.ftruncate(self._fd, 0)
        os.close(self._fd)
        self._fd = None


def _read_pid(fd: int) -> int | None:
    text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None
