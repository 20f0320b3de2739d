"""The HTML report: every expected item appears (or is listed as not produced), images are embedded,
two builds are byte-identical."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

import pytest

from pipeline.report import figure_style, report, report_html, report_items, selection_figures, thesis_comparison
from pipeline.core import thesis
from pipeline.report.grid_tables import THESIS_GRID_TABLES
from pipeline.core.tables import Table, write_table

from test_figures import grid_cells


def _tables(tables_dir: Path) -> None:
    for number, slug, variant in (
        (4, "onlyimp_states_lengths", ""),
        (8, "rottra_states", ""),
        (8, "rottra_states", "_kuka2016"),
        (20, "accuracy", ""),
    ):
        write_table(
            Table(
                number,
                slug,
                f"Caption of table {number}{variant}",
                ("Methods", "Mean | sd"),
                (("4HMMs", "86.9"), ("SwitchFunc", "93.9")),
                notes=(f"Data: {variant or 'sim'}.",),
            ),
            tables_dir / f"table_{number:02d}_{slug}{variant}",
        )
    write_table(
        Table(None, "welch_tests", "Welch's t-tests", ("metric", "task", "p"), (("accuracy", "Overall", "0.01"),)),
        tables_dir / "table_welch_tests",
    )


# The thesis' items and the reference kuka2016 dataset's; its files end in _kuka2016.
ITEMS = report_items.THESIS_ITEMS + report_items.real_items("kuka2016")
DATASETS = ("kuka2016",)


def _figures(figures_dir: Path, rng) -> None:
    cells = grid_cells(12, rng)
    figure_style.save_figure(
        selection_figures.figure_selection_grid(cells, THESIS_GRID_TABLES[12]), figures_dir / "figure_selection_4hmms_states"
    )
    figure_style.save_figure(
        selection_figures.figure_selection_grid(grid_cells(8, rng), THESIS_GRID_TABLES[8]),
        figures_dir / "figure_selection_rottra_states_kuka2016",
    )


@pytest.fixture
def products(tmp_path, rng):
    reports = tmp_path / "reports"
    _tables(reports / "tables")
    _figures(reports / "figures", rng)
    (reports / "rerun" / "4HMMs").mkdir(parents=True)
    for name in ("rotation_00.rrd", "combined_01.rrd"):
        (reports / "rerun" / "4HMMs" / name).write_bytes(b"not a real recording")
    return reports


def _build(reports: Path, out: Path) -> str:
    report.run_report(
        out,
        reports / "tables",
        reports / "figures",
        reports / "rerun",
        expected=ITEMS,
        config_hash="abc123",
        data_date="2016-07-01 (kuka2016 DataRecord)",
        datasets=DATASETS,
    )
    return out.read_text(encoding="utf-8")


def test_two_builds_are_byte_identical(products):
    first = products / "report.html"
    _build(products, first)
    second = products / "again" / "report.html"
    # A second folder: the relative .rrd links differ, so compare against a rebuild in place too.
    _build(products, second)
    rebuilt = products / "report_copy.html"
    _build(products, rebuilt)
    assert first.read_bytes() == rebuilt.read_bytes()
    assert "../rerun/4HMMs/combined_01.rrd" in second.read_text(encoding="utf-8")


def test_every_expected_item_is_shown_or_listed_as_not_produced(products):
    page = _build(products, products / "report.html")
    found = report.find_products(ITEMS, products / "tables", products / "figures", DATASETS)
    assert sum(stem is not None for stem in found.values()) == 7
    for item, stem in found.items():
        if stem is None:
            assert f"{html.escape(item.label)}: not produced" in page, item
        else:
            assert f'id="{stem.name}"' in page, item
    # Present: the tables written above, rendered as HTML tables with their captions and notes.
    assert "<caption>Table 4: Caption of table 4</caption>" in page
    assert "<caption>Table 8: Caption of table 8_kuka2016</caption>" in page
    assert "Mean | sd" in page and "Data: sim." in page
    assert "<caption>Welch&#x27;s t-tests</caption>" in page
    # Absent: named where they belong and in the list at the top.
    assert "Table 5: not produced" in page
    assert "Figure 29: not produced" in page
    top = page.split("<h2", 1)[0]
    assert "Not produced:" in top and "Figure 35" in top


def test_table_8_pattern_does_not_take_the_real_data_variant(products):
    found = report.find_products(ITEMS, products / "tables", products / "figures", DATASETS)
    sim_8 = next(item for item in ITEMS if item.label == "Table 8")
    real_8 = next(item for item in ITEMS if item.name == "table_08_*_kuka2016")
    assert found[sim_8].name == "table_08_rottra_states"
    assert found[real_8].name == "table_08_rottra_states_kuka2016"


def test_figures_are_embedded_not_linked(products):
    page = _build(products, products / "report.html")
    images = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(images) == 2
    png = (products / "figures" / "figure_selection_4hmms_states.png").read_bytes()
    assert all(src.startswith("data:image/png;base64,") for src in images)
    assert base64.b64encode(png).decode() in page


def test_sections_follow_chapter_4_and_rerun_files_are_listed(products):
    page = _build(products, products / "report.html")
    headings = re.findall(r'<h2 id="([a-z_]+)">', page)
    assert headings == [key for key, _ in report_items.SECTIONS]
    assert '<a href="rerun/4HMMs/combined_01.rrd">' in page and "rerun &lt;file&gt;" in page
    assert "abc123" in page and "2016-07-01" in page
    for package in ("numpy", "polars", "matplotlib", "rerun-sdk"):
        assert f"<td>{package}</td>" in page
    assert "0.5 kg, 0.5 kg" in page  # Table 2's virtual mass


def test_build_report_is_pure_and_needs_the_expected_list():
    item = report_items.ReportItem("figure", "figure_99_x", "Figure 99", "summaries")
    page = report.build_report(
        [item],
        tables={},
        figures={},
        resolved={item: None},
        rerun_files=[],
        setup=[("a", "b", "c")],
        provenance=report.Provenance("h", "d", {"numpy": "1"}),
    )
    assert "Figure 99: not produced" in page
    assert page == report.build_report(
        [item],
        tables={},
        figures={},
        resolved={item: None},
        rerun_files=[],
        setup=[("a", "b", "c")],
        provenance=report.Provenance("h", "d", {"numpy": "1"}),
    )


def test_report_item_refuses_an_unknown_section():
    with pytest.raises(ValueError, match="section must be one of"):
        report_items.ReportItem("table", "table_04_*", "Table 4", "appendix")


# --- the thesis' values beside the reproduced tables --------------------------------------------


def _cells(page: str, anchor: str) -> list[list[str]]:
    """The body rows of the table with this id, as unescaped cell texts."""
    body = re.search(rf'<table id="{re.escape(anchor)}">.*?<tbody>(.*?)</tbody>', page, re.S)
    assert body, anchor
    return [[html.unescape(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row)] for row in re.findall(r"<tr>(.*?)</tr>", body.group(1))]


def test_comparison_pairs_cells_by_row_and_column_name_and_says_what_is_missing():
    published = (
        thesis.ThesisValue(20, "4HMMs", "ROTATION mean", "92.0", "%", 847),
        thesis.ThesisValue(20, "4HMMs", "ROTATION deviation", "10.8", "%", 847),
        thesis.ThesisValue(20, "4HMMs", "COMBINED mean", "88.1", "%", 847),
        thesis.ThesisValue(20, "SwitchFunc", "ROTATION mean", "100", "%", 848),
        thesis.ThesisValue(20, "2HMMs_RotTra", "ROTATION mean", "92.9", "%", 846),
    )
    # Columns in another order than the thesis', one row absent, one column absent, a cell without a value, an empty cell.
    table = report_html.TableContent(
        "Table 20", ("Methods", "ROTATION deviation", "ROTATION mean"), (("2HMMs_RotTra", "1.0", ""), ("4HMMs", "–", "90.5"))
    )
    found = thesis_comparison.compare_cells(published, table)
    assert [c.reproduced for c in found] == ["90.5", "–", None, None, None]
    assert found[0].difference == f"{90.5 - 92.0:+.1f}" and found[1].difference is None
    assert all(c.reproduced is None for c in thesis_comparison.compare_cells(published, None))

    page = thesis_comparison.render_comparison(20, found, anchor="t20")
    rows = _cells(page, "t20")
    assert rows[0] == ["4HMMs", "ROTATION mean", "92.0", "90.5", "-1.5", "yes"]
    assert rows[1][3:] == ["–", "–", "–"]
    assert rows[2][3] == rows[3][3] == rows[4][3] == thesis_comparison.NOT_PRODUCED
    # a cell merely present is never called reproduced: it is compared, and near or not by the stated rule
    assert "1 cells compared, 1 within ±5 points" in page and "3 published cells not produced" in page
    assert "reproduced" not in page and "percentage points" in page


def test_a_cell_is_near_the_thesis_only_within_the_stated_tolerance():
    def near(text, reproduced, unit):
        entry = thesis.ThesisValue(20, "r", "c", text, unit, 1)
        return thesis_comparison.is_near(
            thesis_comparison.CellComparison(entry, reproduced, thesis_comparison.cell_difference(reproduced, text))
        )

    assert near("100", "56.1", "%") is False and near("92.0", "87.0", "%") is True and near("92.0", "86.9", "%") is False
    assert near("0.00", "13.50", "switches") is False and near("0.00", "0.10", "switches") is True
    assert near("11.54", "12.69", "s") is True and near("11.54", "12.70", "s") is False  # ±10 % = 1.154 s
    assert near("95.8", "–", "%") is None


def test_differences_come_from_the_printed_digits():
    assert thesis_comparison.cell_difference("98.3", "100") == "-1.7"
    assert thesis_comparison.cell_difference("0.00", "0") == "0.00"  # no "-0.00", no float residue
    assert thesis_comparison.cell_difference("0.3", "0.1") == "+0.2"
    for text in ("–", "x", "85.1 / 93.1", ""):
        assert thesis_comparison.cell_difference(text, "95.8") is None


def test_the_report_shows_the_thesis_values_beside_a_reproduced_table_and_for_a_missing_one(products):
    # A Table 8 as select.grid_table writes it, with a cell the registry does not have (8 states).
    write_table(
        Table(8, "rottra_states", "Accuracy", ("Number of states", "Accuracy (%)"), (("2", "89.1"), ("5", "90.6"), ("8", "50.0"))),
        products / "tables" / "table_08_rottra_states",
    )
    page = _build(products, products / "report.html")
    registered = thesis.values_of(8)
    rows = _cells(page, "table_08_rottra_states-thesis")
    assert len(rows) == len(registered)
    by_row = {row[0]: row for row in rows}
    five = next(e for e in registered if e.row == "5")
    assert by_row["5"][2:] == [five.text, "90.6", f"{90.6 - five.value:+.1f}", "no"]
    assert "8" not in by_row and by_row["3"][3] == thesis_comparison.NOT_PRODUCED
    # Table 22 was not produced: its published cells are still listed, each one not reproduced.
    missing = _cells(page, "table-22-thesis")
    assert len(missing) == len(thesis.values_of(22)) and {row[3] for row in missing} == {thesis_comparison.NOT_PRODUCED}
    # The kuka2016 variant of Table 8 (matching no registered row label here) gets its own comparison.
    assert len(_cells(page, "table_08_rottra_states_kuka2016-thesis")) == len(registered)


def test_a_recorded_dataset_s_tables_go_to_its_section_only(tmp_path):
    """The simulated Table 8's pattern does not take a dataset's Table 8, which its own item does."""
    from pipeline.report.report import find_products
    from pipeline.report.report_items import recorded_items

    tables = tmp_path / "tables"
    tables.mkdir()
    for stem in ("table_08_rottra_states_bags", "table_replay_accuracy_own_bags"):
        (tables / f"{stem}.csv").write_text("a,b\n1,2\n")
    config = {"datasets": {"sim": {"kind": "simulated"}, "bags": {"study": {"grids": [8], "own_methods": ["2HMMs_RotTra"]}}}}
    items = recorded_items(config)
    assert [i.name for i in items][:2] == ["table_08_rottra_states_bags", "table_replay_accuracy_own_bags"]
    assert all(i.section == "recorded" and not i.thesis_values for i in items)
    simulated = next(i for i in report_items.THESIS_ITEMS if i.label == "Table 8")
    found = find_products((simulated, *items), tables, tmp_path / "figures", datasets=("bags",))
    assert found[simulated] is None
    assert found[items[0]].name == "table_08_rottra_states_bags" and found[items[1]].name == "table_replay_accuracy_own_bags"
    assert recorded_items({"datasets": {"bags": {}}}) == ()


def test_the_real_data_section_follows_the_reference_dataset_s_name(tmp_path):
    """A kuka2016 dataset named otherwise gets the same section, from its own files only."""
    tables = tmp_path / "tables"
    tables.mkdir()
    for stem in ("table_08_rottra_states", "table_08_rottra_states_lab2016", "table_replay_agreement_lab2016"):
        (tables / f"{stem}.csv").write_text("a,b\n1,2\n")
    items = report_items.real_items("lab2016")
    assert report_items.real_items(None) == ()
    assert all(item.section == "real" for item in items)
    found = report.find_products(report_items.THESIS_ITEMS + items, tables, tmp_path / "figures", datasets=("lab2016",))
    by_name = {item.name: stem.name if stem else None for item, stem in found.items()}
    assert by_name["table_08_*_lab2016"] == "table_08_rottra_states_lab2016"
    assert by_name["table_replay_agreement_lab2016"] == "table_replay_agreement_lab2016"
    assert by_name["table_08_*"] == "table_08_rottra_states"


def test_every_evaluation_table_has_a_place_on_the_page(monkeypatch, tmp_path):
    """A table of pipeline.report.eval_tables.EVAL_TABLES is shown where THESIS_ITEMS puts it or where its own
    entry says: a new one needs its entry only."""
    from pipeline.report import eval_tables

    for stem, placed in eval_tables.EVAL_TABLES.items():
        named = [item for item in report_items.THESIS_ITEMS if item.kind == "table" and item.matches(stem)]
        assert (len(named) == 1) == (placed is None), stem
    monkeypatch.setitem(
        eval_tables.EVAL_TABLES, "table_switch_rate", eval_tables.Placement("Switches per minute", "summaries", "Mode switches")
    )
    (extra,) = report_items.eval_table_items()
    assert (extra.name, extra.section, extra.subsection) == ("table_switch_rate", "summaries", "Mode switches")
    tables = tmp_path / "tables"
    write_table(Table(None, "switch_rate", "Switches per minute", ("Method", "per min"), (("4HMMs", "2.0"),)), tables / "table_switch_rate")
    out = tmp_path / "report.html"
    report.run_report(
        out,
        tables,
        tmp_path / "figures",
        tmp_path / "rerun",
        expected=report_items.THESIS_ITEMS + (extra,),
        config_hash="abc",
        data_date="test",
    )
    page = out.read_text(encoding="utf-8")
    summaries = page.split('id="summaries"', 1)[1].split("<h2", 1)[0]
    assert "<caption>Switches per minute</caption>" in summaries


def test_the_page_opens_with_what_this_run_finds(products):
    from pipeline.evaluation import findings as fd

    def finding(claim, verdict, cause):
        return fd.Finding(
            claim,
            919,
            "simulated",
            "A = SwitchFunc, B = 4HMMs",
            "accuracy",
            "A higher, p < 0.05",
            "54.4 % vs 91.6 %",
            "Welch",
            3e-8,
            verdict,
            "switchfunc",
            "SwitchFunc 54.4 % vs 4HMMs 91.6 %",
            cause,
        )

    rows = [
        finding("SwitchFunc is the most accurate", fd.REVERSED, "The thesis' person practised first."),
        finding("2HMMs_RotTra and 4HMMs do not differ", fd.REPRODUCED, ""),
        finding("The HMM methods beat SwitchFunc", fd.NOT_SIGNIFICANT, fd.NO_CAUSE),
    ]
    write_table(fd.claims_table(rows, 0.05), products / "tables" / "table_findings_claims")
    page = _build(products, products / "report.html")
    headings = re.findall(r'<h2 id="([a-z_]+)">', page)
    assert headings[0] == "findings" and headings[1] == "setup"
    first = page.split('<h2 id="findings">', 1)[1].split("<h2", 1)[0]
    assert "This run tests 3 claims" in first and "1 reversed, 1 reproduced, 1 not significant" in first
    # one sentence per disagreement, with its likely cause; none for the claim reproduced
    disagreements = first.split('<ul class="findings">', 1)[1].split("</ul>", 1)[0]
    items = re.findall(r"<li>(.*?)</li>", disagreements, re.S)
    assert len(items) == 2 and "SwitchFunc is the most accurate" in items[0] and "Likely cause: (1)." in items[0]
    assert "beat SwitchFunc" in items[1] and "This run shows no likely cause." in items[1]  # "none" is not numbered
    causes = first.split('<ol class="findings">', 1)[1].split("</ol>", 1)[0]
    assert re.findall(r"<li>(.*?)</li>", causes) == ["The thesis&#x27; person practised first."]
    assert "<caption>What this run finds, claim by claim</caption>" in first
    assert first.index("<ul") < first.index("<table")  # the sentences come before the tables
    # the per-comparison table is expected too: listed as not produced where it is missing
    assert "Every comparison behind the claims: not produced" in first


def test_wide_tables_scroll_in_their_own_box():
    table = report_html.TableContent("Table 20", tuple(f"c{k}" for k in range(21)), (tuple("1" * 21),))
    rendered = report_html.render_table(table)
    assert rendered.startswith('<div class="scroll">') and "</table></div>" in rendered
    assert ".scroll{overflow-x:auto" in report_html.CSS
