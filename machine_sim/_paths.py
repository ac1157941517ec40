"""Where the repository's data folders are: resolved from the package (``pip install -e .``)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["MODEL_DIR", "REPO_ROOT", "SCENARIO_DIR"]

REPO_ROOT = Path(__file__).resolve().parents[1]
MODEL_DIR = REPO_ROOT / "models"
SCENARIO_DIR = REPO_ROOT / "scenarios"
