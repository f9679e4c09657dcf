"""``python -m double_integrator_ros.settings [--node NAME] [PATH]``: a node's parameter YAML."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import NODE_NAME, TABLES


def main(argv: list[str] | None = None) -> int:
    """Print the commented parameter YAML of a node (or write it to PATH)."""
    p = argparse.ArgumentParser(prog='python -m double_integrator_ros.settings',
                                description=main.__doc__)
    p.add_argument('--node', choices=sorted(TABLES), default=NODE_NAME,
                   help=f'whose table (default {NODE_NAME})')
    p.add_argument('path', nargs='?', type=Path, help='write here instead of stdout')
    args = p.parse_args(argv)
    text = TABLES[args.node].render_yaml()
    if args.path is not None:
        args.path.write_text(text, encoding='utf-8')
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
