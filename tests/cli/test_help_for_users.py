"""``--help`` is written for users (issue 33): the overview says where to start, every
subcommand has a description of what it does (not only its one-line summary), and no help
text carries the developers' markup (Sphinx roles, double backticks) or a module's docstring."""

from __future__ import annotations

import re

import pytest

from quadtrack.orchestration import cli

MARKUP = re.compile(r":(func|mod|class|meth|data|attr):|``")


def commands() -> dict:
    return next(a for a in cli.parser()._actions if a.dest == "command").choices


def help_of(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as done:
        cli.parser().parse_args([*argv, "--help"])
    assert done.value.code == 0
    return capsys.readouterr().out


def test_the_overview_says_where_to_start(capsys):
    text = help_of(capsys)
    assert text.startswith("usage: quadtrack [-h] [--version] [--traceback] COMMAND ...\n")
    assert "Start with `quadtrack systems`" in text and "docs/cli.md" in text
    assert not MARKUP.search(text) and "This module" not in text
    # every subcommand is listed with its summary under "commands:"
    listed = text[text.index("commands:"):]
    for name in commands():
        assert re.search(rf"^    {re.escape(name)}\b", listed, re.M), name


@pytest.mark.parametrize("name", sorted(commands()))
def test_every_subcommand_describes_itself(name, capsys):
    text = help_of(capsys, name)
    usage, _, rest = text.partition("\n\n")
    assert usage.startswith(f"usage: quadtrack {name}")
    description = rest.split("\n\n")[0]
    assert not description.startswith(("positional arguments:", "options:")), name
    words = " ".join(description.split())
    assert len(words) >= 80 and words[0].isupper() and words.endswith("."), words
    assert all(len(line) <= 79 for line in description.splitlines()), description
    assert not MARKUP.search(text), name
