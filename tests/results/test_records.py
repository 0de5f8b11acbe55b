"""Results records: writing and reading them, the views, the rendered pages, the citation check,
and the repository's own docs (rendered pages current, every cited number in a record)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from xembody.cli import main
from xembody.diagnose.experiment import DiagnoseConfig, DiagnoseResult, TrainingRun
from xembody.diagnose.stats import offline_verdict, verdict, wilson_interval
from xembody.errors import ResultRecordError
from xembody.results import (
    check_citations,
    make_record,
    read_record,
    read_records,
    record_numbers,
    render_view,
    stale_pages,
    write_pages,
    write_record,
)
from xembody.results.citations import check_page

REPO = Path(__file__).resolve().parents[2]
SHA = "0123456789abcdef0123456789abcdef01234567"


def _diagnose_json(path: Path, seeds: int = 1) -> Path:
    """A diagnose.json written by the diagnostic's own result type: panda 48/50 single, 50/50
    pooled; ur5e 42/50 single, 49/50 pooled."""
    robots = ("panda", "ur5e")
    counts = {"panda": (48, 50), "ur5e": (42, 49)}
    runs = [
        TrainingRun(
            r,
            (r,),
            "single",
            1000,
            success={r: wilson_interval(counts[r][0], 50)},
            episode_mse={r: [0.02, 0.03]},
            seed_success={r: [0.96, 0.94, 0.98][:seeds]} if seeds > 1 else {},
        )
        for r in robots
    ]
    runs.append(
        TrainingRun(
            "pooled",
            robots,
            "pooled",
            2000,
            success={r: wilson_interval(counts[r][1], 50) for r in robots},
            episode_mse={r: [0.01, 0.02] for r in robots},
        )
    )
    verdicts = tuple(
        verdict(r, runs[i].success[r], runs[2].success[r]) for i, r in enumerate(robots)
    )
    offline = tuple(
        offline_verdict(r, runs[i].episode_mse[r], runs[2].episode_mse[r])
        for i, r in enumerate(robots)
    )
    result = DiagnoseResult(
        DiagnoseConfig(robots=robots, eval_rollouts=50, seeds=seeds), tuple(runs), verdicts, offline
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(result.to_json())
    return path


def _record(tmp_path: Path, name: str = "lift-toy", **kw: object) -> Path:
    src = _diagnose_json(tmp_path / "out" / name / "diagnose.json")
    record = make_record(
        name,
        command="xembody diagnose --robots panda,ur5e --eval-rollouts 50",
        source=src,
        revision=SHA,
        title="Lift, toy",
        **kw,  # type: ignore[arg-type]
    )
    return write_record(record, tmp_path / "results")


def test_record_round_trip_and_schema(tmp_path: Path) -> None:
    path = _record(tmp_path, machine_note="test")
    assert path == tmp_path / "results" / "lift-toy.record.json"
    record = read_record(path)
    assert record.kind == "diagnose"
    assert record.revision == SHA and not record.revision_dirty
    assert record.machine["cores"] >= 1 and record.machine["note"] == "test"
    assert record.output["config"]["robots"] == ["panda", "ur5e"]
    assert read_records(tmp_path / "results") == [record]
    with pytest.raises(ResultRecordError, match="a record of that name exists"):
        _record(tmp_path)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        ({"schema": 2}, "field 'schema': expected 1, found 2"),
        ({"name": "other"}, "field 'name': expected 'lift-toy' \\(the file name\\)"),
        ({"revision": "abc"}, "field 'revision': expected a 40-digit git sha"),
        ({"extra": 1}, "unknown field\\(s\\) extra"),
    ],
)
def test_bad_record_names_file_and_field(tmp_path: Path, edit: dict, match: str) -> None:
    path = _record(tmp_path)
    data = json.loads(path.read_text())
    data.update(edit)
    path.write_text(json.dumps(data))
    with pytest.raises(ResultRecordError, match=match):
        read_record(path)


def test_bad_name_and_source(tmp_path: Path) -> None:
    src = _diagnose_json(tmp_path / "d.json")
    with pytest.raises(ResultRecordError, match="field 'name'"):
        make_record("Lift_3", command="x", source=src, revision=SHA)
    with pytest.raises(ResultRecordError, match="no such file"):
        make_record("lift", command="x", source=tmp_path / "missing.json", revision=SHA)
    (tmp_path / "other.json").write_text('{"a": 1}')
    with pytest.raises(ResultRecordError, match=r"neither a diagnose\.json"):
        make_record("lift", command="x", source=tmp_path / "other.json", revision=SHA)


def test_diagnose_views(tmp_path: Path) -> None:
    output = json.loads(_diagnose_json(tmp_path / "d.json", seeds=3).read_text())
    success = render_view("diagnose", "success", output)
    assert success[0] == "| training | panda | ur5e |"
    assert success[2] == "| single | 96% (96/94/98) | 84% (96/94/98) |"
    assert success[3] == "| pooled | 100% | 98% |"
    verdicts = render_view("diagnose", "verdicts", output)
    assert verdicts[3].startswith("| ur5e | 84% | 98% | +14 | 0.014 | pooling helps | x0.60 |")
    summary = render_view("diagnose", "summary", output)
    assert summary[3] == "| ur5e | 84% | 98% | +14 (p=0.014) | pooling helps | - |"
    with pytest.raises(ResultRecordError, match="the views"):
        render_view("diagnose", "nope", output)


def test_table_kind(tmp_path: Path) -> None:
    src = tmp_path / "bench.json"
    src.write_text(json.dumps({"columns": ["figure", "rate"], "rows": [["FK", "1,900 /s"]]}))
    record = make_record("bench-fk", command="make bench", source=src, revision=SHA)
    assert record.kind == "table"
    assert render_view("table", None, record.output) == [
        "| figure | rate |",
        "|---|---|",
        "| FK | 1,900 /s |",
    ]


def test_table_brief_view_keeps_the_first_four_columns() -> None:
    output = {"columns": list("abcdef"), "rows": [list(range(6)), list(range(6, 12))]}
    assert render_view("table", "brief", output) == [
        "| a | b | c | d |",
        "|---|---|---|---|",
        "| 0 | 1 | 2 | 3 |",
        "| 6 | 7 | 8 | 9 |",
    ]


def _site(tmp_path: Path, page: str) -> Path:
    _record(tmp_path)
    (tmp_path / "docs").mkdir(exist_ok=True)
    (tmp_path / "README.md").write_text(page)
    return tmp_path


def test_render_pages_and_blocks(tmp_path: Path) -> None:
    root = _site(tmp_path, "# x\n\n<!-- results lift-toy success -->\nstale\n<!-- /results -->\n")
    assert set(stale_pages(root)) == {Path("docs/results.md"), Path("README.md")}
    assert set(write_pages(root)) == {Path("docs/results.md"), Path("README.md")}
    assert stale_pages(root) == []
    readme = (root / "README.md").read_text()
    assert "| pooled | 100% | 98% |" in readme and "stale" not in readme
    page = (root / "docs/results.md").read_text()
    assert '<a id="lift-toy"></a>' in page and "xembody diagnose --robots panda,ur5e" in page
    assert "revision `0123456`" in page
    (root / "README.md").write_text(readme.replace("100%", "99%"))
    assert stale_pages(root) == [Path("README.md")]
    (root / "README.md").write_text("<!-- results nothing -->\n<!-- /results -->\n")
    with pytest.raises(ResultRecordError, match=r"README\.md: results block names the record"):
        stale_pages(root)


def test_citation_rules(tmp_path: Path) -> None:
    path = _record(tmp_path)
    records = {"lift-toy": read_record(path)}
    assert "96" in record_numbers(records["lift-toy"])
    ok = "Pooled ur5e reaches 98%, +14 points (p=0.014; [record](results.md#lift-toy)).\n"
    assert check_page("p.md", ok, records) == []
    wrong = "Pooled ur5e reaches 97% ([record](results.md#lift-toy)).\n"
    assert "number(s) 97 in a paragraph citing lift-toy" in str(
        check_page("p.md", wrong, records)[0]
    )
    pasted = "| training | panda |\n|---|---|\n| single | 96% |\n"
    assert "pasted by hand" in str(check_page("p.md", pasted, records)[0])
    prose = "Pooling helps ur5e (p=0.014), 14 points.\n\nwithin 10% of the command\n"
    problems = check_page("p.md", prose, records, not_results=[r"within 10% of"])
    assert len(problems) == 1 and "p=0.014" in problems[0].message
    unknown = "see <!-- cites nope --> 12%\n"
    assert "no such record" in str(check_page("p.md", unknown, records)[0])
    fenced = "```bash\necho 50%\n```\n"
    assert check_page("p.md", fenced, records) == []


def test_cli_record_and_render(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    repo = tmp_path / "repo"
    repo.mkdir()
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    (repo / "f.txt").write_text("a")
    subprocess.run([*git, "add", "f.txt"], check=True)
    subprocess.run([*git, "commit", "-qm", "c"], check=True)
    sha = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    src = _diagnose_json(repo / "out" / "diagnose.json")
    (repo / "f.txt").write_text("b")
    argv = ["results", "record", "lift-cli", "--from", str(src), "--repo", str(repo)]
    argv += ["--command", "xembody collect --robots panda,ur5e", "--command", "xembody diagnose"]
    argv += ["--results", str(repo / "results"), "--quiet-machine"]
    assert main(argv) == 0
    assert "dirty" in capsys.readouterr().out
    record = read_record(repo / "results" / "lift-cli.record.json")
    assert record.revision == sha.strip() and record.revision_dirty
    assert record.command == "xembody collect --robots panda,ur5e\nxembody diagnose"
    assert record.machine["under_load"] is False
    assert main(["results", "render", "--root", str(repo), "--check"]) == 1
    assert main(["results", "render", "--root", str(repo)]) == 0
    assert main(["results", "render", "--root", str(repo), "--check"]) == 0
    with pytest.raises(SystemExit, match="2"):  # argparse: --from and --command are required
        main([*argv[:3], "bad"])


def test_gitignore_keeps_records_and_drops_outputs() -> None:
    def ignored(path: str) -> bool:
        return subprocess.run(["git", "-C", str(REPO), "check-ignore", "-q", path]).returncode == 0

    assert not ignored("results/lift-3arm.record.json")
    assert not ignored("xembody/results/record.py")
    assert ignored("results/diagnose.json")
    assert ignored("results/lift/diagnose.json")
    assert ignored("results/lift/x.record.json")


def test_repository_results_pages_are_current() -> None:
    """docs/results.md and every embedded block equal their rendering from results/."""
    assert stale_pages(REPO) == [], "run: xembody results render"


def test_repository_docs_cite_only_recorded_numbers() -> None:
    problems = check_citations(REPO)
    assert problems == [], "\n".join(map(str, problems))
