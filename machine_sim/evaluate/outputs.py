"""Output files that are whole or absent: a cheap check before a run, atomic writes after it.

`check_output_path` looks at an output path before the run (it creates nothing), so that a
typo in ``--rrd`` or ``--arrays`` fails in a second, not after the simulation. `atomic_path`
hands out a temporary file beside the target and renames it over the target only when the
writer finished; on any failure the temporary is deleted and the target, if it existed, is
untouched. An OS error on the way (the path is a directory, a parent is a regular file, no
permission, a full disk) becomes an `OutputPathError` naming the option, the path and why.

>>> from pathlib import Path
>>> write_text_atomic("--report", Path("out/run.json"), "{}")  # doctest: +SKIP
PosixPath('out/run.json')
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path

from machine_sim.errors import MachineSimError, OutputPathError

__all__ = ["atomic_path", "check_output_path", "write_bytes_atomic", "write_text_atomic"]

# NAME_MAX is 255 bytes on the usual file systems; the temporary adds a dot, 8 hex digits and
# ".tmp" to the target's name, so the name part is cut to stay below it.
_NAME_PART_MAX = 200
_CREATE_ATTEMPTS = 100


def _why(exc: OSError) -> str:
    """The reason of an OS error, without the path (the message names that already)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"cannot write: {reason[:1].lower()}{reason[1:]}"


def check_output_path(
    option: str, path: str | os.PathLike[str], *, directory: bool = False
) -> None:
    """Raise `OutputPathError` if ``path`` clearly cannot be written as a file; create nothing.

    Checks that the path is not an existing directory, that an existing file there is
    writable, that no parent is a regular file, and that the nearest existing parent directory
    is writable (the file, or the missing directories, are created there). It is a check made
    before a run; the atomic writers report whatever it could not foresee.

    Parameters
    ----------
    option : str
        The command-line option that named the path (``"--rrd"``), for the message.
    path : str or PathLike
        The output file.
    directory : bool, optional
        ``path`` is an output *directory* (``--plots DIR``) to write files in: it may exist
        (then it must be a writable directory) or be created.

    Raises
    ------
    OutputPathError
        ``"--rrd out: is a directory: expected a file name"``, ``"... out/a.txt is a file, not
        a directory"``, ``"... directory out is not writable"``.
    """
    target = Path(path)
    try:
        _check(option, target, directory)
    except OutputPathError:
        raise
    except OSError as exc:  # stat itself failed, e.g. a parent that may not be searched
        raise OutputPathError(option, str(target), f"cannot check: {exc.strerror or exc}") from exc


def _check(option: str, target: Path, directory: bool) -> None:
    where = str(target)
    if directory:
        if target.is_dir():
            if not os.access(target, os.W_OK | os.X_OK):
                raise OutputPathError(option, where, "directory is not writable")
            return
        if target.exists() or target.is_symlink():
            raise OutputPathError(option, where, "is a file: expected a directory")
    elif target.is_dir():
        raise OutputPathError(option, where, "is a directory: expected a file name")
    elif target.exists() and not os.access(target, os.W_OK):
        raise OutputPathError(option, where, "exists and is not writable")
    missing: Path | None = None
    for parent in target.parents:
        if parent.is_dir():
            break
        if parent.exists() or parent.is_symlink():  # a regular file or a broken link
            raise OutputPathError(option, where, f"{parent} is a file, not a directory")
        missing = parent
    else:  # pragma: no cover - a relative path ends at ".", an absolute one at "/"
        return
    # Writing and searching the directory are what creating an entry in it needs.
    if not os.access(parent, os.W_OK | os.X_OK):
        if missing is None:
            raise OutputPathError(option, where, f"directory {parent} is not writable")
        raise OutputPathError(
            option, where, f"cannot create directory {missing}: {parent} is not writable"
        )


def _create_temporary(target: Path) -> Path:
    """An empty new file beside ``target`` (hidden, random name), made with the umask's mode."""
    target.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(_CREATE_ATTEMPTS):
        temporary = target.with_name(f".{target.name[:_NAME_PART_MAX]}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        with contextlib.suppress(OSError):  # replacing a file keeps its permissions
            os.chmod(temporary, stat.S_IMODE(target.stat().st_mode))
        return temporary
    raise FileExistsError(f"no free temporary name beside {target}")  # pragma: no cover


def _fsync(path: Path) -> None:
    """Flush the file's data to disk, so that the renamed file is never empty after a crash."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(option: str, path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary file to write, renamed to ``path`` when the ``with`` block ends normally.

    The temporary lies in the target's directory (created if missing), so the final
    `os.replace` is atomic: readers see the old file or the whole new one, never part of it.
    If the block raises, the temporary is deleted and the exception goes on; an `OSError` from
    the block (other than a `MachineSimError`) becomes an `OutputPathError`.

    Parameters
    ----------
    option : str
        The command-line option that named the path, for the message.
    path : str or PathLike
        The output file; replaced if it exists.

    Yields
    ------
    Path
        The temporary file: it exists and is empty; write it by name or reopen it.

    Raises
    ------
    OutputPathError
        `check_output_path` fails, or creating, writing or renaming the file fails.
    """
    target = Path(path)
    check_output_path(option, target)
    try:
        temporary = _create_temporary(target)
    except OSError as exc:
        raise OutputPathError(option, str(target), _why(exc)) from exc
    try:
        yield temporary
        _fsync(temporary)
        os.replace(temporary, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, MachineSimError):
            raise OutputPathError(option, str(target), _why(exc)) from exc
        raise


def write_bytes_atomic(option: str, path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see `atomic_path`); returns the path written.

    Raises `OutputPathError` naming ``option`` if the file cannot be written."""
    with atomic_path(option, path) as temporary:
        temporary.write_bytes(data)
    return Path(path)


def write_text_atomic(
    option: str, path: str | os.PathLike[str], text: str, encoding: str = "utf-8"
) -> Path:
    """Write ``text`` to ``path`` atomically in ``encoding``, newlines as given; returns the path.

    Raises `OutputPathError` naming ``option`` if the file cannot be written."""
    return write_bytes_atomic(option, path, text.encode(encoding))
