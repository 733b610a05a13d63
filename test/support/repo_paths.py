"""Where the repository's folders are, for tests and benches (the source tree, not an install)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / "config"
SRC = REPO / "src"
