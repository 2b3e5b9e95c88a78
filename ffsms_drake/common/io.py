"""Result folders that are written whole or not at all."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path


class OutputExistsError(FileExistsError):
    """The output folder exists and ``force`` was not given."""


@contextlib.contextmanager
def atomic_output_dir(out_dir, *, force: bool = False):
    """Yield a temporary folder that replaces ``out_dir`` only on success.

    The temporary folder is a sibling of ``out_dir`` (same file system), so the
    final ``os.replace`` is atomic. On any exception the temporary folder is
    removed and ``out_dir`` is left as it was.

    Args:
        out_dir: the final folder.
        force: allow replacing an existing ``out_dir``.

    Raises:
        OutputExistsError: ``out_dir`` exists and ``force`` is false (raised
            before anything is written).
    """
    out = Path(out_dir)
    if out.exists() and not force:
        raise OutputExistsError(f"output folder {out} exists; pass --force to overwrite it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out)


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary sibling renamed into place (as-is, no newline
    translation), so a reader sees the old file or the new one, never half of one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path
