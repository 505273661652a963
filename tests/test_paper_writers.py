"""The paper study's writers on made-up results: templates, cells, the calibration report."""

from __future__ import annotations

import math

import pytest

from hqp_benchmarks.common.tables import DASH, number, percent
from hqp_benchmarks.paper import published
from hqp_benchmarks.paper.calibrate import (
    PARAMETERS,
    CalibrationResult,
    Evaluation,
    _Job,
    paper_terms,
    render,
)
from hqp_benchmarks.paper.report import _paragraphs, _text
from hqp_benchmarks.paper.runs import Settings
from hqp_benchmarks.paper.scenario import Scenario


def test_a_template_paragraph_is_one_line_and_formatted():
    """Wrapped lines join with one space; blank lines separate paragraphs; fields are filled."""
    template = """
        First   paragraph, value
        {x:.2f} and {st.dt:g} s.

        Second.
    """
    assert _paragraphs(template, x=1.234, st=Settings()) == [
        "First paragraph, value 1.23 and 0.01 s.", "Second."]
    assert _text(template, x=0.0, st=Settings()) == [
        "First paragraph, value 0.00 and 0.01 s.", "", "Second."]


def test_missing_values_are_a_dash_and_numbers_keep_their_digits():
    assert percent(0.0416) == "4.16 %"
    assert percent(0.5, 0) == "50 %"
    assert number(1.23456, 3) == "1.235"
    for missing in (None, math.nan, math.inf):
        assert percent(missing) == DASH
        assert number(missing) == DASH


def _params(scale: float) -> dict[str, float]:
    return {n: scale * (i + 1) / 10 for i, n in enumerate(PARAMETERS)}


def _table(text: str, first_header: str) -> list[list[str]]:
    """The body rows of the markdown table whose first header cell is ``first_header``."""
    lines = text.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line[1:-1].split("|")])
    return rows


@pytest.fixture
def capture_result() -> CalibrationResult:
    moves = {"E→A": (0.04, 0.30), "D→F": (0.10, 0.12)}
    ends = {m: (0.001, 0.01) for m in moves}
    evaluations = [Evaluation(_params(1.0 + 0.01 * k), dict(moves), ends, 0.5 + 0.1 * k)
                   for k in range(17)]
    failed = Evaluation(_params(3.0), error="InvalidInputError: no")
    evaluations.insert(3, failed)
    best = evaluations[0]
    sensitivity = {n: (0.7, math.nan) if i == 0 else (0.45, 0.6)
                   for i, n in enumerate(PARAMETERS)}
    return CalibrationResult("calibration.md", best, best, evaluations, sensitivity, 1.0,
                             [failed])


def _job(target: str) -> _Job:
    return _Job(Settings().to_json(), Scenario(), "hqp", 2, True, target)


def test_the_capture_report_sorts_limits_and_explains_the_evaluations(capture_result):
    text = render(capture_result, _job("capture"), "this process", 20, "cmd")
    sens = _table(text.split("## Sensitivity")[1], "parameter")
    assert sens[0] == [PARAMETERS[0], "0.700", "nan", "+0.200"]  # NaN left out of the change
    assert sens[1][1:] == ["0.450", "0.600", "+0.100"]
    rows = _table(text, "d")
    assert len(rows) == 15
    assert [float(r[0]) for r in rows] == sorted(float(r[0]) for r in rows)
    assert rows[0][-2:] == ["4.00 % / 30.00 %", "10.00 % / 12.00 %"]
    assert "## Failed evaluations" in text and "InvalidInputError: no" in text
    assert "the search had not converged" not in text  # the best is the smallest d


def test_the_capture_report_notes_a_better_sensitivity_point(capture_result):
    better = Evaluation(_params(2.0), capture_result.best.metrics, capture_result.best.ends, 0.1)
    capture_result.evaluations.append(better)
    text = render(capture_result, _job("capture"), "this process", 20, "cmd")
    assert "a sensitivity point is better still (d = 0.100" in text
    assert _table(text, "d")[0][0] == "0.100"


def test_the_paper_report_gives_each_tabulated_value_and_its_relative_error():
    metrics = {f"{c} {m}": (1.1 * li, 0.5 * di) for c, row in published.STACK_SIMULATED.items()
               for m, (li, di) in row.items()}
    ends = {k: (0.002, 0.0) for k in metrics}
    activity = {f"{c} translation": (0.25, 0.5, math.nan) for c in published.CASES}
    best = Evaluation(_params(1.0), metrics, ends, 0.4, activity=activity)
    result = CalibrationResult("calibration_paper.md", best, best, [best],
                               {n: (0.5, 0.6) for n in PARAMETERS}, 1.0, [])
    text = render(result, _job("paper"), "this process", 20, "cmd")
    rows = _table(text, "case")
    rel = paper_terms(metrics)
    assert len(rows) == len(rel) == 8
    for row in rows:
        rl, rd = rel[f"{row[0]} {row[1]}"]
        assert row[6] == f"{rl:+.2f} / {rd:+.2f}" == "+0.10 / -0.50"
        assert row[7] == "2.0 mm, 0.0°"
    activity_rows = _table(text.split("Filter activity")[1], "case")
    assert activity_rows[0] == ["1", "translation", "25 %", "50 %", DASH]
    sens = _table(text.split("## Sensitivity")[1], "parameter")
    assert sens[0] == [PARAMETERS[0], "0.500", "0.600"]  # no "largest change" column here
    assert "## Failed evaluations" not in text
