"""Find the bags under the inputs of ``tune-bags``: rosbag2 directories and bag files.

A rosbag2 directory is a folder with a ``metadata.yaml`` (its ``.mcap``/``.db3`` files are
part of it, not separate bags); elsewhere a ``.mcap``, ``.db3`` or ROS 1 ``.bag`` file is a
bag of its own.  Folders are searched recursively, in sorted order, so the same inputs give
the same bags in the same order on every machine.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..core.errors import InputError

BAG_SUFFIXES = ('.mcap', '.db3', '.bag')


def is_rosbag2_dir(path: Path) -> bool:
    """True for a rosbag2 directory (it holds ``metadata.yaml``)."""
    return path.is_dir() and (path / 'metadata.yaml').is_file()


def _walk(root: Path) -> list[Path]:
    found: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        here = Path(dirpath)
        dirnames.sort()
        if 'metadata.yaml' in filenames:
            found.append(here)
            dirnames[:] = []          # a bag's folder holds no further bags
            continue
        found += [here / f for f in sorted(filenames) if f.endswith(BAG_SUFFIXES)]
    return found


def find_bags(inputs: Sequence[str | os.PathLike[str]]) -> tuple[list[Path], list[str]]:
    """Bags under ``inputs`` (deduplicated, in input then sorted order) and problems found.

    An input that does not exist, or a file that is not a bag, is reported in the second
    list ("PATH: reason") and skipped.

    Raises
    ------
    InputError
        No inputs at all, or no bag under any of them.
    """
    if not inputs:
        msg = 'no bag or folder given'
        raise InputError(msg)
    bags: list[Path] = []
    problems: list[str] = []
    for item in inputs:
        p = Path(item)
        if not p.exists():
            problems.append(f'{p}: does not exist')
        elif p.is_file():
            if p.suffix in BAG_SUFFIXES:
                bags.append(p.parent if is_rosbag2_dir(p.parent) else p)
            else:
                problems.append(f'{p}: not a bag (expected a rosbag2 folder, '
                                f'{", ".join(BAG_SUFFIXES)})')
        else:
            bags += _walk(p)
    seen: set[Path] = set()
    unique = []
    for b in bags:
        key = b.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(b)
    if not unique:
        names = ', '.join(repr(str(i)) for i in inputs)
        msg = f'no bags found under {names} (rosbag2 folders with metadata.yaml, ' \
              f'{", ".join(BAG_SUFFIXES)} files)'
        raise InputError(msg)
    return unique, problems
