"""benchmarks/paper.py writes each part into its own section of a results file, in part order, leaving the rest
alone."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def paper(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location("paper_under_test", BENCHMARKS / "paper.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "RESULTS", tmp_path / "results.md")
    yield module
    sys.modules.pop("paper_under_test", None)


def test_sections_replace_themselves_and_keep_part_order(paper):
    paper.RESULTS.write_text("# Results\n\nhand-written text\n")
    paper.write_section("c", "C one")
    paper.write_section("a", "A one")
    paper.write_section("f", "F one")
    paper.write_section("c", "C two")  # a rerun replaces its own section only
    doc = paper.RESULTS.read_text()
    assert doc.startswith("# Results\n\nhand-written text\n") and doc.count(paper.HEADING) == 1
    assert "C one" not in doc and doc.count("<!-- paper.py c -->") == 1
    assert doc.index("A one") < doc.index("C two") < doc.index("F one")
    paper.write_section("b", "B one")
    doc = paper.RESULTS.read_text()
    assert doc.index("A one") < doc.index("B one") < doc.index("C two")


def test_table_formats_rows(paper):
    text = paper.table(["a", "b"], [["x", 0.12345], ["y", 1234.5]])
    assert text.splitlines() == ["| a | b |", "|---|---|", "| x | 0.123 |", "| y | 1234 |"]


def test_best_generalists_pick_the_lowest_capsule_error_and_name_a_missing_checkpoint(
    paper, tmp_path, monkeypatch, capsys
):
    import json

    monkeypatch.setattr(paper, "RUNS", tmp_path / "paper")
    monkeypatch.setattr(paper, "RECORDS", tmp_path / "records")
    ckpts = [tmp_path / f"td3_{s}" / "checkpoint.pt" for s in range(3)]
    (tmp_path / "paper" / "a").mkdir(parents=True)
    (tmp_path / "paper" / "a" / "result.json").write_text(
        json.dumps({"learners": {"td3": {"pos_err_m": [1.38, 0.49, 0.19], "checkpoints": [str(c) for c in ckpts]}}})
    )
    with pytest.raises(SystemExit, match="no checkpoint here"):  # part a's table came from records: nothing to fly
        paper.best_generalists()
    ckpts[0].parent.mkdir()
    ckpts[0].write_bytes(b"")
    assert paper.best_generalists() == {"td3": str(ckpts[0])}
    assert "td3_1" in capsys.readouterr().out  # the better runs that cannot be flown are named
    ckpts[2].parent.mkdir()
    ckpts[2].write_bytes(b"")
    assert paper.best_generalists() == {"td3": str(ckpts[2])}


def test_tables_come_from_the_records_alone(paper, tmp_path, monkeypatch):
    """``paper.py tables`` rebuilds a part's section from its JSON record: the command line and the table, figures
    from the record, nothing else (the prose around it is the results file's own)."""
    import json

    monkeypatch.setattr(paper, "RECORDS", tmp_path / "records")
    (tmp_path / "records").mkdir()
    metrics = {"pos_err_m": 0.5, "ori_err_deg": 10.0}
    record = {
        "command": "python benchmarks/paper.py e",
        "wall_s": 71,
        "date": "2026-12-21",
        "commit": "abc1234",
        "conditions": {"nominal": {}, "faults": {"probability": 0.125}},
        "capsule": {"controller": {"nominal": metrics, "faults": {"pos_err_m": 0.035, "ori_err_deg": 34.8}}},
    }
    (tmp_path / "records" / "e.json").write_text(json.dumps(record))
    paper.RESULTS.write_text("# Results\n\nprose about part e\n")
    paper.tables(None)
    doc = paper.RESULTS.read_text()
    assert "prose about part e" in doc
    section = doc[doc.index("<!-- paper.py e -->") : doc.index("<!-- /paper.py e -->")]
    assert "`python benchmarks/paper.py e` (71 s, 2026-12-21, commit abc1234)" in section
    assert "| controller | 0.5 | 0.035 | 10 | 34.8 |" in section
    assert "<!-- paper.py a -->" not in doc  # no record, no section


def test_the_best_generalist_is_the_lowest_orientation_error_over_both_budgets(paper, tmp_path, monkeypatch):
    """Parts b, e and f fly each learner's run that holds its attitude best, whether trained at equal agent-steps (a)
    or at equal wall clock (a_wall_<task>), and whose checkpoint is still here; a record without orientation errors
    counts after every one that has them."""
    import json

    monkeypatch.setattr(paper, "RUNS", tmp_path / "paper")
    monkeypatch.setattr(paper, "RECORDS", tmp_path / "records")
    ckpts = {name: tmp_path / name / "checkpoint.pt" for name in ("a0", "a1", "w0", "w1")}
    for c in ckpts.values():
        c.parent.mkdir()
        c.write_bytes(b"")
    results = {
        "a": {"ppo": {"pos_err_m": [0.1, 0.5], "ori_err_deg": [40.0, 12.0], "checkpoints": ["a0", "a1"]}},
        "a_wall_pilot": {"ppo": {"pos_err_m": [0.2, 0.3], "ori_err_deg": [8.0, 90.0], "checkpoints": ["w0", "w1"]}},
    }
    for part, learners in results.items():
        for p in learners.values():
            p["checkpoints"] = [str(ckpts[c]) for c in p["checkpoints"]]
        (tmp_path / "paper" / part).mkdir(parents=True)
        (tmp_path / "paper" / part / "result.json").write_text(json.dumps({"learners": learners}))
    assert paper.best_generalists() == {"ppo": str(ckpts["w0"])}
    (tmp_path / "paper" / "a_wall_pilot" / "result.json").unlink()
    assert paper.best_generalists() == {"ppo": str(ckpts["a1"])}  # by orientation, not by position
    ckpts["a1"].unlink()  # a better run that cannot be flown gives way to the next one here
    assert paper.best_generalists() == {"ppo": str(ckpts["a0"])}
    # a run folder gone: its record in benchmarks/records/paper/ still names the runs
    (tmp_path / "records").mkdir()
    (tmp_path / "records" / "a_wall_pilot.json").write_text(json.dumps({"learners": results["a_wall_pilot"]}))
    assert paper.best_generalists() == {"ppo": str(ckpts["w0"])}
    for c in ckpts.values():
        c.unlink(missing_ok=True)
    with pytest.raises(SystemExit, match="no checkpoint here"):
        paper.best_generalists()
