"""Project-wide lint, the equivalent of ament_flake8 + ament_pep257 (ruff, pyproject.toml)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LINTED = ('double_integrator_ros', 'test', 'bench')


def test_ruff_clean() -> None:
    proc = subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--no-cache', '--output-format', 'concise',
         *LINTED],
        cwd=REPO, capture_output=True, text=True, timeout=300.0)
    assert 'No module named ruff' not in proc.stderr, 'ruff is not installed (requirements.txt)'
    assert proc.returncode == 0, f'ruff check {" ".join(LINTED)}:\n{proc.stdout}{proc.stderr}'


def _defines_code(tree: ast.Module) -> bool:
    return any(isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
               for node in ast.walk(tree))


def _has_future_annotations(tree: ast.Module) -> bool:
    return any(isinstance(node, ast.ImportFrom) and node.module == '__future__'
               and any(alias.name == 'annotations' for alias in node.names)
               for node in tree.body)


def test_future_annotations_in_modules_with_code() -> None:
    # docs/ARCHITECTURE.md (Conventions: typing): `from __future__ import annotations`
    # wherever functions or classes are defined
    missing = []
    for path in sorted((REPO / 'double_integrator_ros').rglob('*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
        if _defines_code(tree) and not _has_future_annotations(tree):
            missing.append(str(path.relative_to(REPO)))
    assert missing == [], f'missing `from __future__ import annotations`: {missing}'
