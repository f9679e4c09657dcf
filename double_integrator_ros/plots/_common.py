"""What every plot module shares: the Agg backend and one way to finish a figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig: Any, path: str | Path, title: str | None = None, *,
                fontsize: float = 10, dpi: int = 100) -> Path:
    """Title (optional), tight layout, write the PNG at ``path``, close; return the path."""
    if title is not None:
        fig.suptitle(title, fontsize=fontsize)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
