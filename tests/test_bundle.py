"""Bundle helpers (the bundle itself is checked end to end in test_cli_deduce.py)."""

from __future__ import annotations

import json

import numpy as np

from fmu_moda.bundle.writer import _strict, report_text, slug


def test_slug_makes_file_names():
    assert slug("quarter car with driver") == "quarter_car_with_driver"
    assert slug("Fig. 1 spring-mass system, rigid coupling") == "Fig._1_spring-mass_system_rigid_coupling"
    assert slug("...") == "system"


def test_strict_json_has_no_non_finite_numbers():
    data = _strict({"a": [1.0, float("inf"), np.float64("-inf")], "b": float("nan"), "c": "x"})
    assert data == {"a": [1.0, "inf", "-inf"], "b": "nan", "c": "x"}
    json.dumps(data, allow_nan=False)
    # Objects and lists of plain values alone (as a candidate's ranks) are taken whole, as copies;
    # one non-finite float among them is still written as a string.
    ranks = {"Tire": 1, "Seat": 0}
    assert _strict(ranks) == ranks and _strict(ranks) is not ranks
    assert _strict({"a": float("inf"), "b": 2}) == {"a": "inf", "b": 2}
    assert _strict([1, None, "x", True, float("-inf")]) == [1, None, "x", True, "-inf"]
    assert _strict((1, "x")) == [1, "x"]


def _nested(depth: int):
    """A report-like value: objects, lists, tuples and scalars, down to ``depth``."""
    if depth == 0:
        return [1, 2.5, -0.0, "ε ≤ 1/ratio", None, True, float("inf"), float("nan"), np.float64(3.25), np.int64(7)]
    return {
        "name": f"level {depth}",
        "empty list": [],
        "empty object": {},
        "pair": (depth, -depth),
        "items": [_nested(depth - 1), {"x": depth}],
        "nested": _nested(depth - 1),
    }


def test_report_text_is_json_dumps_indented_down_to_its_depth_and_compact_below():
    report = _nested(6)
    # Expanded all the way down it is, character for character, what json.dumps(indent=2) writes.
    indented = json.dumps(_strict(report), indent=2, allow_nan=False, default=lambda v: v.item())
    assert report_text(report, depth=100) == indented
    text = report_text(report)
    assert json.loads(text) == json.loads(indented)
    lines = text.splitlines()
    assert lines[0] == "{" and lines[-1] == "}" and len(lines) < len(indented.splitlines()) / 2
    # Items of depth 4 are one line each, indented by 2 spaces a level; nothing deeper has a line of its own.
    assert max(len(line) - len(line.lstrip(" ")) for line in lines) == 8
    assert '        "nested": {"name": "level 2", ' in text


def test_the_progression_figure_is_given_what_it_draws_and_draws_the_same_from_it(project, tmp_path):
    # The bundle gives it the result without its timings (which differ from
    # run to run), so that it is drawn once for the same content; the
    # oracle is the figure drawn from the whole result.
    from fmu_moda.bundle.figures import progression_figure
    from fmu_moda.bundle.writer import PROGRESSION_KEYS
    from fmu_moda.pipeline.deduction import deduce_workflow

    deduction = deduce_workflow(project / "workflows" / "quarter_car_extended_moda.yaml", progress=lambda line: None)
    whole = deduction.result.to_dict()
    given = {key: whole[key] for key in PROGRESSION_KEYS}
    assert "counters" in whole and "counters" not in given
    order = list(deduction.result.ranks)
    progression_figure(whole, order, tmp_path / "whole.png", title="t", froi=100.0)
    progression_figure(given, order, tmp_path / "given.png", title="t", froi=100.0)
    assert (tmp_path / "whole.png").read_bytes() == (tmp_path / "given.png").read_bytes()


def test_a_bundle_written_again_copies_its_figures_from_the_cache(project, tmp_path, monkeypatch):
    from fmu_moda import cache_folder
    from fmu_moda.bundle import drawing, figure_cache, writer
    from fmu_moda.bundle.writer import write_bundle
    from fmu_moda.pipeline.deduction import deduce_workflow

    workflow = project / "workflows" / "quarter_car_tire_deflection.yaml"
    deduction = deduce_workflow(workflow, progress=lambda line: None)
    monkeypatch.setenv(cache_folder.ENVIRONMENT_VARIABLE, str(tmp_path / "cache"))  # no figure kept yet
    asked, real = [], drawing.start
    monkeypatch.setattr(drawing, "start", lambda jobs: asked.append([job[0] for job in jobs]) or real(jobs))
    shared, real_sharing = [], writer._sharing_cores
    monkeypatch.setattr(writer, "_sharing_cores", lambda draw: shared.append(len(asked)) or real_sharing(draw))
    assert not figure_cache.drawn_before([workflow])
    for name in ("first", "second"):
        write_bundle(deduction, tmp_path / name, progress=lambda line: None, linear_fmu=False, simulation_check=False)
    assert asked == [["progression_figure", "pole_zero_figure"], ["bode_figure"], [], []]
    assert shared == [1]  # one BLAS thread while the first bundle's figures were drawn; none to share after
    assert figure_cache.drawn_before([workflow])
    first = sorted((tmp_path / "first" / "figures").iterdir())
    assert len(first) == 3
    for figure in first:
        assert (tmp_path / "second" / "figures" / figure.name).read_bytes() == figure.read_bytes()
