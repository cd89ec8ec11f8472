"""Figures by role (smic.plotting) for a user model compiled at run time and for model 1.

The figures are inspected as matplotlib objects: every task row's figure names the row and its
unit, the force figure has a line at F_d and the ±5 % band, the contact time is marked on every
time plot, every line is in its legend, legends lie outside the data area, and no label reads
"task units" or "m or rad". Each check is also run on a mutated figure or a wrong expected
value, to show that it fails when the figure is wrong.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import smic
from smic.plotting import plot_run, role_figures
from smic.plotting import style as st

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "docs" / "examples"
FORBIDDEN = ("task units", "m or rad")


@pytest.fixture(scope="module", params=["arm3", "model1-wall"])
def run(request):
    if request.param == "arm3":  # the tutorial robot, compiled by the config's model_file
        cfg = smic.load_config(EXAMPLES / "arm3_wall.toml")
    else:
        cfg = smic.scenario("model1-wall")
    r = smic.simulate(cfg)
    assert r.success, r.message
    return r


@pytest.fixture(scope="module")
def figures(run):
    return role_figures(run)


def _model(run):
    return smic.get_model(run.config.model)


def _time_axes(fig):
    """The visible axes of a figure that plot against time."""
    return [a for a in fig.axes if a.get_visible() and a.get_lines()]


def _texts(fig):
    """Every text shown: suptitle, titles, axis labels, legend entries."""
    out = [fig.get_suptitle()]
    for a in fig.axes:
        out += [a.get_title(), a.get_xlabel(), a.get_ylabel()]
        if a.get_legend() is not None:
            out += [t.get_text() for t in a.get_legend().get_texts()]
    return out


def check_task_row(fig, row: str, unit: str) -> None:
    scale, shown = st.display_unit(unit)
    assert any(row in a.get_title() for a in fig.axes), (row, [a.get_title() for a in fig.axes])
    ylabels = [a.get_ylabel() for a in _time_axes(fig)]
    assert ylabels and all(row in y and f"[{shown}]" in y for y in ylabels), (row, ylabels)


def check_force(fig, F_d: float) -> None:
    """A horizontal line at F_d labelled in the legend, and the band F_d ± 5 %."""
    (ax,) = _time_axes(fig)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("$F_d$")]
    assert len(lines) == 1, [ln.get_label() for ln in ax.get_lines()]
    y = np.asarray(lines[0].get_ydata(), dtype=float)
    assert np.allclose(y, F_d, rtol=1e-12, atol=0.0), (y, F_d)
    assert lines[0].get_label() in legend
    bands = [p for p in ax.patches if "5 %" in p.get_label()]
    assert len(bands) == 1
    y0, y1 = bands[0].get_y(), bands[0].get_y() + bands[0].get_height()  # axhspan: data y
    assert np.isclose(y0, 0.95 * F_d) and np.isclose(y1, 1.05 * F_d), (y0, y1)


def check_contact_marked(fig, t_c: float) -> None:
    for a in _time_axes(fig):
        marks = [ln for ln in a.get_lines()
                 if np.allclose(ln.get_xdata(), t_c, rtol=0, atol=1e-12)
                 and len(ln.get_xdata()) == 2]
        assert marks, f"no contact mark at t_c = {t_c} in {a.get_title()!r}"


def check_legends(fig) -> None:
    """Every labelled line is in its axis' legend, and the legend is outside the data area."""
    fig.draw_without_rendering()
    for a in _time_axes(fig):
        leg = a.get_legend()
        assert leg is not None, a.get_title()
        texts = {t.get_text() for t in leg.get_texts()}
        for ln in a.get_lines():
            assert ln.get_label() in texts, (a.get_title(), ln.get_label(), texts)
        box, area = leg.get_window_extent(), a.get_window_extent()
        assert box.x0 >= area.x1 - 1e-6 or box.y1 <= area.y0 or box.y0 >= area.y1, \
            f"legend over the data of {a.get_title()!r}"


def test_every_task_row_figure_names_its_row_and_unit(run, figures):
    model = _model(run)
    for row, unit in zip(model.task_rows, model.task_units):
        check_task_row(figures[f"task_{row}"], row, unit)
    # the check fails on a figure of another row and on a label without the unit
    rows = model.task_rows
    with pytest.raises(AssertionError):
        check_task_row(figures[f"task_{rows[0]}"], rows[1], model.task_units[1])
    fig = figures[f"task_{rows[0]}"]
    ax = _time_axes(fig)[0]
    label = ax.get_ylabel()
    ax.set_ylabel(rows[0])
    try:
        with pytest.raises(AssertionError):
            check_task_row(fig, rows[0], model.task_units[0])
    finally:
        ax.set_ylabel(label)


def test_task_row_lines_are_value_and_reference(run, figures):
    """The solid line is x_d + e of the row, the dashed one x_d (display units)."""
    model = _model(run)
    for row, unit in zip(model.task_rows, model.task_units):
        scale, _ = st.display_unit(unit)
        ax = _time_axes(figures[f"task_{row}"])[0]
        value, desired = ax.get_lines()[:2]
        xd = run[model.channel("reference", row)]
        e = run[model.channel("error", row)]
        np.testing.assert_allclose(value.get_ydata(), scale * (xd + e), rtol=0, atol=1e-12)
        np.testing.assert_allclose(desired.get_ydata(), scale * xd, rtol=0, atol=1e-12)
    # an angle row is shown in degrees: the tutorial's pitch_e and no row of model 1
    assert any(model.task_angles) == (model.name == "arm3")


def test_force_figure_has_the_F_d_line_and_band(run, figures):
    F_d = float(np.linalg.norm(run.config.task.F_d))
    assert F_d > 0
    check_force(figures["force"], F_d)
    with pytest.raises(AssertionError):  # a wrong value of the line fails
        check_force(figures["force"], 1.1 * F_d)


def test_force_check_fails_without_the_F_d_line(run):
    fig = role_figures(run)["force"]
    (ax,) = _time_axes(fig)
    [ln for ln in ax.get_lines() if ln.get_label().startswith("$F_d$")][0].remove()
    with pytest.raises(AssertionError):
        check_force(fig, float(np.linalg.norm(run.config.task.F_d)))


def test_F_d_comes_from_the_config(run):
    """Another task.F_d in the config moves the line (the figure reads the run's config)."""
    F_d = np.asarray(run.config.task.F_d, dtype=float)
    cfg = run.config.replace({"task.F_d": list(2.0 * F_d)})
    fake = smic.SimResult(run.time, run.data, run.channels, run.units, run.success, run.status,
                          run.message, cfg, run.meta)
    check_force(role_figures(fake)["force"], 2.0 * float(np.linalg.norm(F_d)))


def test_contact_marked_on_every_time_plot(run, figures):
    model = _model(run)
    t_c = st.contact_time(run.time, run[model.channel("contact_force")])
    assert math.isfinite(t_c)
    for name, fig in figures.items():
        check_contact_marked(fig, t_c)
    with pytest.raises(AssertionError):
        check_contact_marked(figures["force"], t_c + 0.5)


def test_legends_complete_and_outside_the_data(run, figures):
    for fig in figures.values():
        check_legends(fig)
    fig = role_figures(run)["force"]
    (ax,) = _time_axes(fig)
    ax.legend(loc="center")  # over the data: the check fails
    with pytest.raises(AssertionError):
        check_legends(fig)


def test_no_placeholder_units(run, figures):
    for name, fig in figures.items():
        for text in _texts(fig):
            assert not any(f in text for f in FORBIDDEN), (name, text)


def test_flexible_figure_shows_coordinate_and_quasi_static(run, figures):
    model = _model(run)
    fig = figures["flexible"]
    for c in model.flexible:
        axes = [a for a in fig.axes if a.get_title() == f"flexible coordinate {c}"]
        assert len(axes) == 1
        scale, _ = st.display_unit(run.units[run.channels.index(model.channel("coordinate", c))])
        q, qs = axes[0].get_lines()[:2]
        np.testing.assert_allclose(q.get_ydata(), scale * run[model.channel("coordinate", c)])
        np.testing.assert_allclose(qs.get_ydata(),
                                   scale * run[model.channel("quasi_static", c)])


def test_plot_run_writes_png_and_pdf(run, tmp_path):
    model = _model(run)
    files = plot_run(run, tmp_path / "figs", formats=("png", "pdf"), dpi=40)
    stems = [f"task_{r}" for r in model.task_rows] + ["force", "flexible", "inputs",
                                                      "sliding", "overview"]
    assert [p.name for p in files] == [f"{model.name}_{s}.{fmt}" for s in stems
                                       for fmt in ("png", "pdf")]
    magic = {".png": b"\x89PNG\r\n\x1a\n", ".pdf": b"%PDF-"}
    for p in files:
        assert p.read_bytes().startswith(magic[p.suffix]), p
    with pytest.raises(ValueError, match="svg"):
        plot_run(run, tmp_path / "bad", formats=("svg",))


def test_library_names_no_builtin_model_or_its_channels():
    """smic.plotting knows roles only: no built-in model's name, nor a channel name that is
    particular to one (channels every model records, like the contact force, are roles)."""
    models = [smic.get_model(n) for n in smic.list_models()]
    builtins = [m for m in models if m.builtin]
    shared = set.intersection(*(set(m.channels) for m in models))
    names = ({m.name for m in builtins}
             | {n for m in builtins for n in m.channels + m.task_rows + m.coordinates} - shared)
    src = ROOT / "python" / "smic" / "plotting"
    found = {(p.name, n) for p in src.glob("*.py") for n in names
             if f'"{n}"' in p.read_text() or f"'{n}'" in p.read_text()}
    assert not found, found
    # the scan finds a name where one is written
    paper = (ROOT / "python" / "smic" / "paper" / "figures_model1.py").read_text()
    assert any(f'"{n}"' in paper for n in names)
