"""Write files atomically: a temp file in the target's folder, renamed over it on success.

A failed run therefore leaves neither a half-written file nor a stray temp file.
"""

import contextlib
import errno
import os
import tempfile
from pathlib import Path

from .errors import InputError


class OutputError(InputError):
    """An output path that cannot be used: a folder, a wrong file type, one of the inputs, or a
    place that cannot be written. Exit code 2, like any other bad argument."""


def _check_parents(target):
    for parent in target.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"cannot write here: {parent} is a file, not a folder", where=str(target))
            return


def same_file(a, b) -> bool:
    """Whether two paths name one file (the same path, or links to one file)."""
    a, b = Path(a), Path(b)
    return (a.exists() and b.exists() and os.path.samefile(a, b)) or a.resolve() == b.resolve()


def refuse_in_place_copy(source, target, option="-o/--out-dir"):
    """An explicit output that is the input itself: refused (in place is what no option does)."""
    if same_file(source, target):
        raise OutputError(f"the output would overwrite the input {source}: leave out {option} to write into "
                          f"it in place", where=str(target))


def check_output(target, inputs=(), suffixes=None, what="output"):
    """Refuse an output path before any work is done.

    ``inputs``: files this run reads and must not overwrite; ``suffixes``: allowed endings
    (e.g. (".xlsx", ".xlsm")). Returns the target as a Path.
    """
    target = Path(target)
    if str(target) in ("", "-") or target.is_dir():
        raise OutputError(f"the {what} must be a file name, not a folder", where=str(target))
    if suffixes and target.suffix.lower() not in suffixes:
        raise OutputError(f"the {what} must end in {' or '.join(suffixes)}", where=str(target))
    _check_parents(target)
    parent = target.parent if str(target.parent) else Path(".")
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent  # the folder that will hold the new folders
    if not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write here: {parent} is not writable", where=str(target))
    for source in inputs:
        source = Path(source)
        same = source.exists() and target.exists() and os.path.samefile(source, target)
        if same or source.resolve() == target.resolve():
            raise OutputError(f"the {what} would overwrite the input {source}", where=str(target))
    return target


@contextlib.contextmanager
def atomic_path(target):
    """Yield a temporary path next to ``target``; on normal exit rename it to ``target``.

    On an exception the temporary file is removed and ``target`` is left as it was.
    """
    target = Path(target)
    if target.is_dir():
        raise OutputError("is a folder; give a file name", where=str(target))
    _check_parents(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise OutputError(f"cannot write here: {exc.strerror or exc}", where=str(target)) from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        try:
            yield tmp
        except OSError as exc:
            if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EFBIG):
                raise OutputError(f"cannot write here: {exc.strerror}", where=str(target)) from None
            raise
        # mkstemp creates 0600; give the result the usual permissions (respecting umask).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise OutputError(f"cannot write here: {exc.strerror or exc}", where=str(target)) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes_atomic(target, data: bytes):
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(target, text: str, encoding="utf-8"):
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding=encoding, newline="")
