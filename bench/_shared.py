"""Where the benchmarks find the project's shared, unshipped bags (``../shared/bags``).

``$DIR_SHARED_BAGS`` when set, else the first existing ``shared/bags`` next to the
repository or next to its parent (a git worktree under ``wt/``), else the first candidate
(so a message can name it).
"""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def shared_bags() -> Path:
    """The shared bag folder (see the module docstring)."""
    env = os.environ.get('DIR_SHARED_BAGS')
    if env:
        return Path(env)
    candidates = [REPO.parent / 'shared' / 'bags', REPO.parent.parent / 'shared' / 'bags']
    return next((c for c in candidates if c.is_dir()), candidates[0])
