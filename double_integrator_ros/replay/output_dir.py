"""The replay's output directory: built aside, installed in one rename, stale parts removed.

A replay builds its output in a hidden sibling of ``--out``, ``.<name>.<random>.partial``
in the same parent directory, and renames it to ``<name>`` when complete, so the output
appears complete or not at all.  ``--force`` first moves the old output into
``.<name>.<random>.old`` (deleted right after the swap).

While it runs, the replay holds an exclusive ``flock`` on the file ``.owner`` inside its
partial directory (the file also names the pid, for people).  The kernel drops the lock
when the process ends in any way, ``kill -9`` included, so every run first removes the
partial and old directories in the output's parent whose ``.owner`` it can lock: their
owner is dead.  A lock it cannot take belongs to a live replay (kept); a directory
without ``.owner`` was not made this way (kept: not ours to judge).  A lock, unlike a pid,
cannot be taken over by a new process that reuses the pid, and works across pid
namespaces and on network file systems with lock support.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import IO

from ..core.errors import BagError, ConfigError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: partials are not cleaned up
    fcntl = None  # type: ignore[assignment]

OWNER_FILE = '.owner'
#: Suffixes of the directories a replay makes next to its output.
SUFFIXES = ('.partial', '.old')
_CREATING = '.creating'


def check_paths(bag: Path, out: Path, force: bool) -> None:
    """Refuse a missing input, an output that overlaps it, or an existing one without force."""
    src = bag.resolve()
    dst = out.resolve()
    if not bag.exists():
        msg = f'input bag {str(bag)!r} does not exist'
        raise BagError(msg)
    # the output may be neither the input, nor inside an input directory, nor contain it
    inside = src.is_dir() and src in dst.parents
    if dst == src or inside or dst in src.parents:
        msg = (f'output directory {str(out)!r} would overlap the input {str(bag)!r}; '
               f'choose a directory outside the bag')
        raise ConfigError(msg)
    if dst.exists() and not force:
        msg = f'output directory {str(out)!r} exists; use --force to replace it'
        raise ConfigError(msg)
    if dst.exists() and not dst.is_dir():
        msg = f'output path {str(out)!r} exists and is not a directory'
        raise ConfigError(msg)


def _owner_dead(path: Path) -> bool:
    """True if ``path/.owner`` exists and its lock is free (the owner process has ended)."""
    if fcntl is None:
        return False
    try:
        fd = os.open(path / OWNER_FILE, os.O_RDONLY)
    except OSError:
        return False  # no owner file (or unreadable): not ours to judge
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False  # held by a live replay, or no lock support here
    finally:
        os.close(fd)  # also releases a lock just taken
    return True


def remove_stale_partials(parent: Path) -> list[Path]:
    """Remove the partial/old directories of dead replays in ``parent``; return them."""
    removed: list[Path] = []
    try:
        entries = list(parent.iterdir())
    except OSError:
        return removed
    for p in sorted(entries):
        if (p.name.startswith('.') and p.name.endswith((*SUFFIXES, _CREATING))
                and p.is_dir() and not p.is_symlink() and _owner_dead(p)):
            shutil.rmtree(p, ignore_errors=True)
            if not p.exists():
                removed.append(p)
    return removed


class PartialDir:
    """A new owner-locked hidden directory ``.<out.name>.<random><suffix>`` next to ``out``.

    The lock is taken before the directory gets its final name, so no run ever sees an
    unlocked partial of a live process.  :meth:`release` drops the owner file and the lock
    (before the directory is renamed into place or deleted).
    """

    def __init__(self, out: Path, suffix: str = '.partial') -> None:
        tmp = Path(tempfile.mkdtemp(prefix=f'.{out.name}.', suffix=_CREATING, dir=out.parent))
        self.path = tmp
        self._lock: IO[str] | None = None
        try:
            self._lock = (tmp / OWNER_FILE).open('w', encoding='utf-8')
            self._lock.write(f'{os.getpid()}\n')
            self._lock.flush()
            if fcntl is not None:
                try:
                    fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    pass  # no lock support here: it is just not cleaned up if killed
            final = tmp.with_name(tmp.name[:-len(_CREATING)] + suffix)
            os.rename(tmp, final)
            self.path = final
        except BaseException:
            self.remove()
            raise
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.path, 0o777 & ~umask)  # mkdtemp makes it 0700; the result is ordinary

    def release(self) -> None:
        """Remove the owner file and drop the lock (idempotent)."""
        if self._lock is None:
            return
        try:
            os.unlink(self.path / OWNER_FILE)
        except OSError:
            pass
        self._lock.close()
        self._lock = None

    def remove(self) -> None:
        """Delete the directory and everything in it."""
        self.release()
        shutil.rmtree(self.path, ignore_errors=True)


def install_output(partial: PartialDir, dst: Path, force: bool) -> None:
    """Rename the finished partial directory to ``dst`` (replacing it with ``force``)."""
    if dst.exists():
        if not force:
            msg = f'output directory {str(dst)!r} appeared meanwhile; not replaced'
            raise ConfigError(msg)
        trash = PartialDir(dst, '.old')
        os.rename(dst, trash.path / 'old')
        partial.release()
        os.rename(partial.path, dst)
        trash.remove()
    else:
        partial.release()
        os.rename(partial.path, dst)
