"""docs/sweeps.md lists the metric definitions generated from smic.analysis.definitions."""

from pathlib import Path

from smic.analysis import markdown_table

DOC = Path(__file__).resolve().parents[2] / "docs" / "sweeps.md"
BEGIN, END = "<!-- metric-table:begin -->\n", "\n<!-- metric-table:end -->"


def test_the_docs_metric_table_is_the_definitions_table():
    text = DOC.read_text()
    table = text[text.index(BEGIN) + len(BEGIN):text.index(END)]
    assert table == markdown_table(), (
        "docs/sweeps.md is out of date; paste the output of "
        "python -c 'from smic.analysis import markdown_table; print(markdown_table())' "
        "between the metric-table markers")
