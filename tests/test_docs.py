"""The examples in the README and in docstrings run as written."""

from __future__ import annotations

import doctest
from pathlib import Path

import g4
import g4._notation

ROOT = Path(__file__).parents[1]


def test_readme_session() -> None:
    result = doctest.testfile(str(ROOT / "README.md"), module_relative=False)
    assert result.attempted > 0 and result.failed == 0


def test_docstring_examples() -> None:
    for module in (g4, g4._notation):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0, module.__name__
