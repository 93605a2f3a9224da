"""Every command the README gives runs as written: each recipe line's configuration resolves (a dry run),
each ``make`` target exists.

The hydra recipes are run with the README's arguments plus ``--cfg job --resolve``: hydra composes the config,
applies every override (an unknown key or a bad value fails) and prints it, running nothing.
``train_lecropfollow.py`` takes ``--cfg job`` itself; ``ship_agent.py`` (argparse) is checked with ``--help``.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: recipes whose arguments are not a hydra config
ARGPARSE = {"ship_agent.py"}


def readme_commands(text: str) -> list[str]:
    """The command lines of the README's ``bash`` blocks (comments dropped, ``&&`` chains split)."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("  #", 1)[0].split(" # ", 1)[0].strip()
            if line.startswith("#") or not line:
                continue
            commands += [part.strip() for part in line.split("&&")]
    return commands


def _recipe_commands() -> list[str]:
    return [c for c in readme_commands(README.read_text()) if c.startswith(".venv/bin/python recipes/")]


def test_the_readme_gives_the_two_commands_and_recipes():
    commands = readme_commands(README.read_text())
    assert "make demo" in commands and "make test" in commands
    assert len(_recipe_commands()) >= 10


def test_readme_make_targets_exist():
    targets = set(re.findall(r"^([a-z][\w-]*):", (ROOT / "Makefile").read_text(), flags=re.M))
    for command in readme_commands(README.read_text()):
        if command.startswith("make "):
            assert command.split()[1] in targets, f"README: {command!r}: no such Makefile target"


def test_the_parser_reads_chains_and_comments():
    text = "```bash\n.venv/bin/python recipes/a.py x=1 && .venv/bin/python recipes/b.py  # note\n# only a comment\n```\n"
    assert readme_commands(text) == [".venv/bin/python recipes/a.py x=1", ".venv/bin/python recipes/b.py"]


@pytest.mark.slow
@pytest.mark.parametrize("command", _recipe_commands())
def test_readme_recipe_command_resolves(command):
    argv = shlex.split(command)
    script = Path(argv[1])
    assert (ROOT / script).is_file(), f"README: {command!r}: {script} does not exist"
    extra = ["--help"] if script.name in ARGPARSE else ["--cfg", "job"]
    if script.name not in ARGPARSE and script.name != "train_lecropfollow.py":
        extra.append("--resolve")
    proc = subprocess.run([sys.executable, str(script), *argv[2:], *extra], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, f"README: {command!r} does not resolve:\n{proc.stderr[-3000:]}"
