"""The one progress display: without a terminal one line per tenth, with --no-progress nothing."""

from __future__ import annotations

import io

from xembody._progress import progress_bar


def test_without_a_terminal_it_prints_one_line_per_tenth() -> None:
    out = io.StringIO()
    bar = progress_bar(150, "collect", "ep", stream=out)
    for i in range(150):
        bar.set_postfix(steps=i)
        bar.update(1)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10, lines
    assert lines[0].startswith("collect: 10% (15/150 ep) ")
    assert lines[-1].startswith("collect: 100% (150/150 ep) ") and lines[-1].endswith("steps=149")


def test_a_resumed_or_unfinished_run_and_no_progress() -> None:
    out = io.StringIO()
    bar = progress_bar(10, "build", "file", initial=6, stream=out)
    bar.update(1)  # 70%
    bar.close()  # stopped early: the final line says where
    assert out.getvalue().splitlines() == [
        line for line in out.getvalue().splitlines() if line.startswith("build: ")
    ]
    assert [line.split(" (")[0] for line in out.getvalue().splitlines()] == ["build: 70%"] * 2
    silent = io.StringIO()
    quiet = progress_bar(10, "x", stream=silent, enabled=False)
    quiet.update(10)
    quiet.close()
    assert silent.getvalue() == "" and not quiet.enabled


def test_an_unknown_total_prints_at_each_power_of_two_and_the_end() -> None:
    out = io.StringIO()
    bar = progress_bar(None, "ingest: checking", "ep", stream=out)
    for _ in range(20):
        bar.update(1)
    bar.close()
    lines = out.getvalue().splitlines()
    counts = [line.removeprefix("ingest: checking: ").split(" ep")[0] for line in lines]
    assert counts == ["1", "2", "4", "8", "16", "20"]
    assert lines[-1].startswith("ingest: checking: 20 ep ") and lines[-1].endswith(" ep/s")
    exact = io.StringIO()
    bar = progress_bar(None, "x", stream=exact)
    bar.update(4)
    bar.close()  # the count of the last line is the final one: not repeated
    assert len(exact.getvalue().splitlines()) == 1
