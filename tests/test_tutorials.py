"""The tutorial pages run as written and print what they show.

Each ```console block of docs/tutorials/*.md is a shell session: `$ ` lines are commands, the
lines after one are what it prints (its stdout). The pages run in the order of the site's
navigation, in one working directory that holds the repository's configs and stage folders
(a later page may use an earlier one's runs/), with the package's `ccgp` on PATH. Printed
durations (`12.3 s`, `4.1 ms`) differ from machine to machine and are compared as `<time>`;
everything else must match line by line, since every stage is seeded.

Minutes of CPU: `make tutorials` (CI) runs them; `make test` does not (marker `tutorial`).
`python -m tests.test_tutorials PAGE ...` reruns a page's commands and writes what they print
into it (in a fresh working directory, after the pages before it in the navigation).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.helpers import REPO

BLOCK = re.compile(r"```console\n(.*?)```", re.S)
DURATION = re.compile(r"\d+(?:\.\d+)?\s?(?:s|ms|µs|min)\b")
MARK = "@@tutorial-command@@"


def tutorial_pages() -> list[Path]:
    """docs/tutorials/*.md in the site's navigation order."""
    nav = yaml.safe_load((REPO / "mkdocs.yml").read_text())["nav"]
    (tutorials,) = [entry["Tutorials"] for entry in nav if "Tutorials" in entry]
    return [REPO / "docs" / next(iter(page.values())) for page in tutorials]


def sessions(text: str) -> list[tuple[str, list[str]]]:
    """(command, expected stdout lines) of every `$ ` line in the page's console blocks."""
    out: list[tuple[str, list[str]]] = []
    for block in BLOCK.findall(text):
        for line in block.splitlines():
            if line.startswith("$ "):
                out.append((line[2:], []))
            elif out:
                out[-1][1].append(line)
    return out


def _normalised(lines: list[str]) -> list[str]:
    return [DURATION.sub("<time>", line.rstrip()) for line in lines if line.strip()]


def make_workdir(root: Path) -> Path:
    """A working directory with the repository's configs and stage folders."""
    for name in ("configs", "train", "plan"):
        (root / name).symlink_to(REPO / name)
    return root


def run_page(page: Path, workdir: Path) -> list[str]:
    """What each command of the page prints, run in order in one shell in `workdir`.

    Raises:
        AssertionError: a command exits non-zero (naming it, with its stderr).
    """
    commands = sessions(page.read_text())
    assert commands, f"{page.name} shows no command"
    script = "set -e\n" + "".join(f"echo {MARK}\n{command}\n" for command, _ in commands)
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "PYTHONPATH": str(REPO),
        "RERUN_TELEMETRY_ENABLED": "false",
    }
    proc = subprocess.run(
        ["bash", "-c", script], cwd=workdir, env=env, capture_output=True, text=True
    )
    printed = proc.stdout.split(MARK + "\n")[1:]
    assert proc.returncode == 0, f"{page.name}: `{commands[len(printed) - 1][0]}`\n{proc.stderr}"
    return printed


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return make_workdir(tmp_path_factory.mktemp("tutorials"))


@pytest.mark.tutorial
@pytest.mark.parametrize("page", tutorial_pages(), ids=lambda p: p.stem)
def test_tutorial_runs_as_written(page: Path, workdir: Path) -> None:
    commands = sessions(page.read_text())
    for (command, expected), got in zip(commands, run_page(page, workdir), strict=True):
        assert _normalised(got.splitlines()) == _normalised(expected), f"{page.name}: {command}"


def update_page(page: Path, workdir: Path) -> None:
    """Write what the page's commands print into its console blocks."""
    printed = iter(run_page(page, workdir))

    def fill(block: re.Match) -> str:
        lines = []
        for line in block.group(1).splitlines():
            if line.startswith("$ "):
                lines += [line, *next(printed).rstrip("\n").splitlines()]
        return "```console\n" + "\n".join(lines) + "\n```"

    page.write_text(BLOCK.sub(fill, page.read_text()))


if __name__ == "__main__":
    import tempfile

    pages = tutorial_pages()
    wanted = [pages.index(Path(arg).resolve()) for arg in sys.argv[1:]]
    with tempfile.TemporaryDirectory() as tmp:
        root = make_workdir(Path(tmp))
        for index, page in enumerate(pages[: max(wanted) + 1]):
            (update_page if index in wanted else run_page)(page, root)
