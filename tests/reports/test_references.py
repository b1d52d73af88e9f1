"""Published references: the transcriptions agree with the paper's .tex, and our LaTeX reproduces Tables 1 and 2."""

from __future__ import annotations

import re
import statistics
from pathlib import Path

import pytest

from reports.references import (
    REFERENCE_SETS,
    load_reference,
    place_references,
    reference_ids,
    reference_table,
    resolve_reference_names,
)
from reports.tables import Cell, Column, ResultTable, finalize, to_csv, to_latex, to_markdown

PAPER = Path("/work/shared/paper/mvr-paper.tex")
needs_paper = pytest.mark.skipif(not PAPER.is_file(), reason=f"{PAPER} not available")

# ------------------------------------------------------------------ a small, independent .tex table reader

_NUM = re.compile(r"-?\d+(?:\.\d+)?")


def _tabular(tex: str, label: str | None = None) -> str:
    start = tex.index("\\label{" + label + "}") if label else 0
    begin = tex.index("\\begin{tabular}", start)
    end = tex.index("\\end{tabular}", begin)
    body = tex[begin:end]
    return body[body.index("}", body.index("}") + 1) + 1:]  # drop \begin{tabular}{spec}


def _plain(title: str) -> str:
    title = re.sub(r"\\(?:ac|textbf|emph)\{([^}]*)\}", r"\1", title)
    return title.replace("\\_", "_").strip()


def parse_tex_cell(text: str) -> dict[str, object]:
    """Printed numbers, bold mean, check mark of a cell such as ``$\\mathbf{927.47\\pm1.83}$~\\cmark``."""
    body = text.replace("\\cmark", "")
    nums = _NUM.findall(body)
    bold = bool(nums) and re.search(r"\\(?:mathbf|textbf)\{\s*" + re.escape(nums[0]), body) is not None
    return {"nums": nums, "bold": bold, "check": "\\cmark" in text}


def parse_tex_table(tex: str, label: str | None = None) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """(header titles, [(row title, raw cells)]) of the first tabular after ``\\label{label}``."""
    rows = []
    for chunk in _tabular(tex, label).split("\\\\"):
        lines = [ln.split("%")[0] for ln in chunk.splitlines()]
        chunk = " ".join(ln for ln in lines if ln.strip())
        for rule in ("\\toprule", "\\midrule", "\\bottomrule"):
            chunk = chunk.replace(rule, "")
        if chunk.strip():
            rows.append([c.strip() for c in chunk.split("&")])
    header, body = rows[0], rows[1:]
    if _plain(header[0]) == "Category":  # multirow category column
        header, body = header[1:], [r[1:] for r in body]
    return [_plain(h) for h in header], [(_plain(r[0]), r[1:]) for r in body]


def _task_key(title: str) -> str:
    return title.lower()


def _numbers(cell: Cell) -> list[str]:
    out = [f"{cell.mean:.{cell.mean_decimals}f}"]
    if cell.std is not None:
        out.append(f"{cell.std:.{cell.std_decimals}f}")
    return out


PAPER_IDS = [i for i in reference_ids() if load_reference(i).tex_label]


# ------------------------------------------------------------------ transcriptions against the paper

@needs_paper
@pytest.mark.parametrize("ref_id", PAPER_IDS)
def test_transcription_matches_paper_tex(ref_id: str) -> None:
    """Every printed number (with its precision), every bold mean and every check mark equals the .tex."""
    ref = load_reference(ref_id)
    header, rows = parse_tex_table(PAPER.read_text(), ref.tex_label)
    table = reference_table(ref)
    if ref.transposed_in_source:  # methods as rows, tasks as columns
        tasks = [_task_key(h) for h in header[1:]]
        assert tasks == ref.tasks
        assert len(rows) == len(ref.columns)
        tex_cells = {(t, col.key): row[1][j] for col, row in zip(ref.columns, rows, strict=True)
                     for j, t in enumerate(tasks)}
    else:
        assert len(header) - 1 >= len(ref.columns)
        by_title = {_task_key(title): cells for title, cells in rows}
        summary_titles = {s for s, _ in ref.summary_rows}
        assert [t for t in by_title if t not in {s.lower() for s in summary_titles} and t != "average rank"] \
            == ref.tasks
        tex_cells = {(t, col.key): by_title[t][j] for t in ref.tasks for j, col in enumerate(ref.columns)}
        for title, cells in ref.summary_rows:
            tex_row = by_title[title.lower()]
            for j, cell in enumerate(cells):
                assert cell is not None and parse_tex_cell(tex_row[j])["nums"] == _numbers(cell), (title, j)
    for (task, key), raw in tex_cells.items():
        printed = parse_tex_cell(raw)
        cell = table.cells[(task, key)]
        assert printed["nums"] == _numbers(cell), (ref_id, task, key, raw)
        if ref.bold_best:
            assert printed["bold"] == cell.bold, (ref_id, task, key, raw)
        else:
            assert not printed["bold"]
        assert printed["check"] == cell.mark, (ref_id, task, key, raw)
    if ref.bold_best:
        for title, cells in table.summary_rows:
            tex_row = dict((_task_key(t), c) for t, c in rows)[title.lower()]
            for j, col in enumerate(ref.columns):
                assert parse_tex_cell(tex_row[j])["bold"] == cells[col.key].bold, (title, col.key)


@needs_paper
@pytest.mark.parametrize("ref_id", ["paper-table1", "paper-table2"])
def test_printed_average_rank_matches_paper(ref_id: str) -> None:
    ref = load_reference(ref_id)
    _, rows = parse_tex_table(PAPER.read_text(), ref.tex_label)
    rank_row = dict(rows)["Average Rank"]
    assert [parse_tex_cell(c)["nums"][0] for c in rank_row[: len(ref.columns)]] == ref.printed_average_rank


@pytest.mark.parametrize(
    ("ref_id", "ranks"),
    [("paper-table1", ["1.67", "3.11", "3.78", "2.89", "3.56"]),
     ("paper-table2", ["1.50", "2.20", "2.40", "2.00", "3.90"])],
)
def test_average_ranks_reproduce_the_paper(ref_id: str, ranks: list[str]) -> None:
    table = reference_table(ref_id)
    assert [f"{table.ranks[c.key]:.2f}" for c in table.columns] == ranks
    assert load_reference(ref_id).printed_average_rank == ranks


def test_table2_needs_min_ties() -> None:
    """Averaged ties would not give the paper's Table 2 ranks (MVR 2.20 instead of 1.50)."""
    table = reference_table("paper-table2")
    table.ties = "average"
    finalize(table)
    assert f"{table.ranks['mvr']:.2f}" == "2.20"


@needs_paper
@pytest.mark.parametrize("ref_id", ["paper-table1", "paper-table2"])
def test_generated_latex_reproduces_paper_table(ref_id: str) -> None:
    """Our booktabs LaTeX of the reference data has the paper's header, cells, bold, marks, bars and rank row."""
    ref = load_reference(ref_id)
    paper_header, paper_rows = parse_tex_table(PAPER.read_text(), ref.tex_label)
    latex = to_latex(reference_table(ref))
    ours_header, ours_rows = parse_tex_table(latex)
    assert ours_header == paper_header
    assert [t for t, _ in ours_rows] == [t for t, _ in paper_rows]
    for (title, ours), (_, paper) in zip(ours_rows, paper_rows, strict=True):
        assert len(ours) == len(paper), title
        for a, b in zip(ours, paper, strict=True):
            if "/" in b and "$" not in b:  # the 'Success / Max Return' column, e.g. "700 / 1000"
                assert a.replace(" ", "") == b.replace(" ", "")
            elif "textemdash" in b:
                assert "textemdash" in a
            else:
                assert parse_tex_cell(a) == parse_tex_cell(b), (title, a, b)
    for rule in ("\\toprule", "\\bottomrule"):
        assert latex.count(rule) == 1
    if ref_id == "paper-table1":  # dynamic | static rule and the check-mark symbol
        assert re.search(r"Slide &[^\n]*\\\\\n\\midrule\nStand &", latex)
        assert latex.count("~\\cmark") == 11
        assert "\\textbf{1.67}" in latex


def test_table1_marks_and_bold_by_hand() -> None:
    t = reference_table("paper-table1")
    bold = sorted((task, k) for (task, k), c in t.cells.items() if c.bold)
    assert bold == sorted([("walk", "mvr"), ("run", "mvr"), ("stair", "tqc"), ("slide", "mvr"), ("stand", "mvr"),
                           ("sit_simple", "dreamerv3"), ("sit_hard", "mvr"), ("balance_simple", "vlm-rm"),
                           ("balance_hard", "vlm-rm")])
    marked = sorted((task, k) for (task, k), c in t.cells.items() if c.mark)
    assert marked == sorted([("walk", "mvr"), ("walk", "roboclip"), ("walk", "dreamerv3"), ("run", "mvr"),
                             ("slide", "mvr"), ("stand", "mvr"), ("stand", "roboclip"), ("sit_simple", "mvr"),
                             ("sit_simple", "tqc"), ("sit_simple", "dreamerv3"), ("sit_hard", "mvr")])
    assert t.cells[("stand", "tqc")].text() == "576.59 ± 371.0"  # printed precision kept
    md = to_markdown(t)
    assert "| Walk | **927.47 ± 1.83** ✓ |" in md and "| Average rank | **1.67** | 3.11 |" in md


# ------------------------------------------------------------------ published (non-paper) numbers

def test_tdmpc2_cw10_is_consistent() -> None:
    """Per-seed values average to the printed means, and the CW10 mean row is the mean of the task means."""
    ref = load_reference("tdmpc2-cw10")
    assert not ref.comparable and "100-step" in ref.env_version
    for (task, key), extra in ref.extras.items():
        j = [c.key for c in ref.columns].index(key)
        if "seeds" in extra:
            assert statistics.mean(extra["seeds"]) == pytest.approx(ref.rows[task][j].mean, abs=6e-4), (task, key)
    assert ref.rows["hammer"][2].mean == 0.1 and ref.rows["shelf-place"][2].n == 2
    (title, means), = ref.summary_rows
    assert title == "CW10 mean"
    for j, m in enumerate(means):
        assert statistics.mean(ref.rows[t][j].mean for t in ref.tasks) == pytest.approx(m.mean, abs=6e-4)


@pytest.mark.parametrize("ref_id", ["humanoidbench-h1hand", "humanoidbench-hand-ablation"])
def test_humanoidbench_seed_values_match_printed(ref_id: str) -> None:
    """Seeds are printed to 0.1, so the mean and sample std (ddof=1) agree with the printed ones to about 0.1."""
    ref = load_reference(ref_id)
    assert not ref.comparable
    for (task, key), extra in ref.extras.items():
        cell = ref.rows[task][[c.key for c in ref.columns].index(key)]
        assert statistics.mean(extra["seeds"]) == pytest.approx(cell.mean, abs=0.051)
        if cell.std is not None:
            assert statistics.stdev(extra["seeds"]) == pytest.approx(cell.std, abs=0.1)


def test_every_reference_has_source_and_environment() -> None:
    assert len(reference_ids()) == 21
    for ref_id in reference_ids():
        ref = load_reference(ref_id)
        assert ref.source and ref.env_version and ref.suite in ("humanoid", "cw10"), ref_id
        for t in ref.tasks:
            assert len(ref.rows[t]) == len(ref.columns)
    assert set(REFERENCE_SETS["all"]) == set(reference_ids())


def test_resolve_reference_names() -> None:
    assert resolve_reference_names("paper") == ["paper-table1", "paper-table2"]
    assert resolve_reference_names("tdmpc2, paper-table2,paper") == ["tdmpc2-cw10", "paper-table2", "paper-table1"]
    with pytest.raises(ValueError, match=r"unknown reference set 'papers'; valid: all, humanoidbench, paper"):
        resolve_reference_names("papers")
    with pytest.raises(KeyError, match="unknown reference table 'nope'"):
        load_reference("nope")


def _our_cw10_table() -> ResultTable:
    cells = {("push", "mvr"): Cell(0.6, 0.49, n=5), ("push", "task-only"): Cell(0.2, 0.4, n=5),
             ("hammer", "mvr"): Cell(0.0, 0.0, n=5), ("hammer", "task-only"): Cell(0.2, 0.4, n=5)}
    table = ResultTable(name="cw10", suite="cw10", metric="success", tasks=["hammer", "push"],
                        columns=[Column("mvr", "MVR", "mvr"), Column("task-only", "TQC", "task-only")], cells=cells)
    return finalize(table)


def test_place_references_beside_ours() -> None:
    ours = _our_cw10_table()
    both = place_references(ours, "paper,tdmpc2")
    keys = [c.key for c in both.columns]
    assert keys[:2] == ["mvr", "task-only"] and "paper-table2:mvr" in keys and "tdmpc2-cw10:dreamerv3-1m" in keys
    assert [c.key for c in ours.columns] == ["mvr", "task-only"]  # the original is untouched
    assert both.cells[("push", "paper-table2:roboclip")].mean == 0.3
    assert both.cells[("hammer", "tdmpc2-cw10:dreamerv3-1m")].text() == "0.100"
    # references are neither bold nor ranked; our ranks are unchanged (hammer: TQC 1, MVR 2; push: MVR 1, TQC 2)
    assert not any(c.bold for (t, k), c in both.cells.items() if ":" in k)
    assert both.ranks == {"mvr": 1.5, "task-only": 1.5}
    titles = {c.key: c.title for c in both.columns}
    assert titles["paper-table2:dreamerv3"] == "DreamerV3 [paper T2]†"
    assert titles["paper-table2:mvr"] == "MVR [paper T2]"
    assert "not strictly comparable" in " ".join(both.notes)
    # humanoid references are not placed beside a cw10 table
    assert not any(k.startswith("paper-table1") for k in keys)
    csv_text = to_csv(both)
    assert "task,cw10,push,paper-table2:roboclip,RoboCLIP [paper T2],paper-table2,roboclip,,0.3,0.4,,,,0,0," in csv_text


def test_the_simba_reference_holds_the_papers_simba_rows_for_the_simba_grid():
    ref = load_reference("paper-simba")
    values = {t: [c.mean for c in cells] for t, cells in ref.rows.items()}
    assert values == {"stand": [906.94, 814.53], "run": [741.16, 817.69], "slide": [577.87, 814.53],
                      "sit_hard": [783.95, 785.23]}
    assert [(c.title, c.method, c.agent) for c in ref.columns] == [("Simba", "task-only", "simba-sac"),
                                                                   ("Simba+MVR", "mvr", "simba-sac")]
    assert ref.tex_label == "tab:simba_followup" and ref.seeds == 3 and ref.suite == "humanoid"
    assert any("taken from the MVR paper's table" in n for n in ref.notes)
    assert "paper-simba" in REFERENCE_SETS["paper-appendix"]
    from experiments import GRIDS
    from experiments.grids import SIMBA_AGENT

    assert GRIDS["simba"].source == ref.tex_label and SIMBA_AGENT == "simba-sac"
