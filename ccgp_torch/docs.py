"""Regenerate the config reference in README.md: `python -m ccgp_torch.docs README.md`."""

from __future__ import annotations

import sys
from pathlib import Path

from ccgp_torch.config import reference_markdown
from ccgp_torch.files import atomic_write_text

START, END = "<!-- config-reference:start -->", "<!-- config-reference:end -->"


def update_readme(path: Path) -> None:
    text = path.read_text()
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    atomic_write_text(path, f"{head}{START}\n{reference_markdown()}\n{END}{tail}")


if __name__ == "__main__":
    update_readme(Path(sys.argv[1] if len(sys.argv) > 1 else "README.md"))
