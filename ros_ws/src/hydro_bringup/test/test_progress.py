"""The one progress display of the long commands: a line redrawn on a terminal, else quiet."""
import io
import sys

import pytest

from hydro_bringup.progress import Progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def stderr(monkeypatch):
    def use(terminal: bool, wanted: str | None = None) -> io.StringIO:
        out = Terminal() if terminal else io.StringIO()
        monkeypatch.setattr(sys, "stderr", out)
        if wanted is None:
            monkeypatch.delenv("HYDRO_PROGRESS", raising=False)
        else:
            monkeypatch.setenv("HYDRO_PROGRESS", wanted)
        return out
    return use


def test_where_stderr_is_not_a_terminal_it_is_quiet_unless_asked(stderr):
    out = stderr(terminal=False)
    p = Progress("sweep x")
    for i in range(101):
        p(i, 100)
    p.close()
    assert out.getvalue() == ""
    out = stderr(terminal=False, wanted="1")
    p = Progress("sweep x")
    for i in range(101):
        p(i, 100)
    lines = out.getvalue().splitlines()
    assert len(lines) == 11                          # one per tenth of the way, 0 % to 100 %
    assert lines[1].startswith("sweep x: 10/100 runs (10 %), ")
    assert lines[-1].startswith("sweep x: 100/100 runs (100 %), ")


def test_on_a_terminal_one_line_is_redrawn_a_few_times_a_second(stderr):
    out = stderr(terminal=True)
    p = Progress("design robust", unit="")
    for i in range(1000):                            # far faster than the redraw period
        p(i, 1000, "nec: candidates run at every corner")
    p(1000, 1000, "nec: candidates run at every corner")
    p(0, 4, "nec: margins of the candidates, best RMS first")    # a new part: drawn at once
    p.close()
    text = out.getvalue()
    draws = text.split("\r")[1:]
    assert 3 <= len(draws) <= 10                     # the first, the end, the new part
    assert "1000/1000, " in draws[-2] and "~0 s left" in draws[-2]
    assert draws[-1].startswith("\033[Kdesign robust: nec: margins") and "0/4, 0 s" in draws[-1]
    assert text.endswith("\n") and text.count("\n") == 1      # close ends the line, once
    out = stderr(terminal=True, wanted="0")
    Progress("sim nominal")(1, 2)
    assert out.getvalue() == ""
