"""The help and the examples say what the tool does: where the push acts on a body of one's own,
which commands take a URDF, where the URDF conventions are written."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest
from click.testing import CliRunner

from pinbal.cli import cli

ROOT = Path(__file__).resolve().parent.parent


def help_of(*command: str) -> str:
    """``pinbal COMMAND --help``, its lines joined (click wraps the text at the terminal's width)."""
    result = CliRunner().invoke(cli, [*command, "--help"], terminal_width=200)
    assert result.exit_code == 0, result.output
    return " ".join(result.output.split())


@pytest.mark.parametrize("command", ["solve", "lqr"])
def test_the_push_option_names_the_push_site(command):
    text = help_of(command)
    push = text[text.index("--push FLOAT"):text.index("--foot-scale FLOAT")]
    assert "'push' link" in push and "mid-torso on the built-in bodies" in push, push


def test_the_summary_of_pinbal_does_not_put_every_push_at_mid_torso():
    text = help_of()
    assert "pushed at mid-torso" not in text
    assert "push site" in text and "mid-torso on the built-in bodies" in text


@pytest.mark.parametrize("command, start, end", [("reproduce", "--body TEXT", "--jobs INTEGER"),
                                                 ("library", "Usage:", "Options:")])
def test_the_commands_that_take_a_body_say_it_may_be_a_urdf(command, start, end):
    text = help_of(command)
    where = text[text.index(start):text.index(end)]
    assert "path to a URDF" in where, where


def test_own_body_points_to_where_the_conventions_are_written():
    docstring = ast.get_docstring(ast.parse((ROOT / "examples" / "own_body.py").read_text()))
    assert "pinbal --help" not in docstring  # it does not hold them
    assert all(name in docstring for name in ("docs/your-own-body.md", "README.md", "Conventions", "pinbal template"))
    readme = (ROOT / "README.md").read_text()
    conventions = readme[readme.index("\n## Conventions\n"):]
    conventions = conventions[:conventions.index("\n## ", 1)]
    for text in (conventions, (ROOT / "docs" / "your-own-body.md").read_text()):
        text = " ".join(text.split()).lower()
        for rule in ("the root link is `foot`", "a link `push` on a fixed joint", "0 -1 0", "<limit lower upper effort>",
                     "`<inertial>`"):
            assert rule in text, rule
    template = CliRunner().invoke(cli, ["template"]).output
    assert "pinbal's conventions" in template and 'a link named "push"' in template
