"""The live progress of a solve: a status line at every DDP iteration, on a terminal only."""
from __future__ import annotations

import io
import re

from click.testing import CliRunner

from pinbal.cli import cli
from pinbal.control.optimize import Report, solve_push
from pinbal.live_line import LiveLine
from pinbal.model.body import load_body


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_status_lines_name_the_rung_the_guess_the_iteration_and_the_cost():
    status, lines = [], []
    solve_push(load_body("two_link"), 5.0, report=Report(line=lines.append, status=status.append))
    pattern = re.compile(r"^\+(2\.500|5\.000) N s \(rung (1|2)/2\): (screening|refining) the .+ guess.*, "
                         r"iteration \d+, cost \d+\.\d{4}, \d+\.\d s$")
    assert status and all(pattern.match(text) for text in status), status[:3]
    assert {text.split(":")[0] for text in status} == {"+2.500 N s (rung 1/2)", "+5.000 N s (rung 2/2)"}
    assert not any("iteration" in text for text in lines)  # the permanent lines stay per rung


def test_the_status_line_is_drawn_on_a_terminal_and_cleared_at_the_end():
    terminal, pipe = _Terminal(), io.StringIO()
    for stream in (terminal, pipe):
        with LiveLine(stream) as live:
            live.line("a permanent line")
            live.status("iteration 1")
            live.status("iteration 2")  # within REFRESH of the first: not drawn
    drawn = terminal.getvalue()
    assert "  a permanent line\n" in drawn and "  iteration 1\r" in drawn and "iteration 2" not in drawn
    assert drawn.endswith("\r" + " " * len("  iteration 1") + "\r")  # cleared: the next output starts clean
    assert pipe.getvalue() == "  a permanent line\n"


def test_piped_stderr_gets_the_permanent_lines_only():
    result = CliRunner().invoke(cli, ["solve", "--body", "two_link", "--push", "5"])
    assert result.exit_code == 0, result.output
    assert "rung 2/2" in result.output and "balances" in result.output
    assert "iteration 1," not in result.output
