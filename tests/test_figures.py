"""Figures: written at ≥ 150 dpi; y limits follow the signal, not a one-sample spike (which is
annotated) nor rounding noise; fallen runs get their own panels; sweep figures carry units."""

import numpy as np
import pytest
from PIL import Image

from mip_mj.plotting import pyplot, robust_ylim
from mip_mj.report.figures import control_figure, overlay_figure, states_figure
from mip_mj.robot.params import TABLE1
from mip_mj.scenario import load
from mip_mj.scenario.windows import disturbance_windows
from mip_mj.sim.loop import simulate
from mip_mj.sweep.figures import write_figures


def dpi(path):
    return Image.open(path).info["dpi"][0]


def test_a_one_sample_spike_is_clipped_and_annotated_and_noise_stays_flat():
    t = np.arange(0, 5, 0.001)
    u = 0.01 * np.sin(t)
    u[1000] = -0.75
    fig, (a, b) = pyplot().subplots(2)
    robust_ylim(a, [u], 0.01, "N·m", t)
    lo, hi = a.get_ylim()
    assert -0.02 < lo < -0.009 and 0.009 < hi < 0.02  # the sine sets the scale
    (note,) = [c for c in a.get_children() if hasattr(c, "get_text") and "peak" in c.get_text()]
    assert "-0.75 N·m at t = 1.000 s" in note.get_text()
    robust_ylim(b, [1e-13 * np.sin(t)], 0.5, "deg")
    assert b.get_ylim() == pytest.approx((-0.5, 0.5))
    pyplot().close(fig)


def test_report_figures_are_written_at_150_dpi_with_fallen_runs_apart(tmp_path):
    sc = load("tracking", ["sim.duration=3"])
    ok = simulate(sc)
    paper_delta = load("tracking", ["sim.duration=3", "controller.params.boundary_layer=0.001"])
    fell = simulate(paper_delta, sc.base_params().scaled(dict.fromkeys(TABLE1, 0.75)))
    assert fell.status == "fallen"  # the paper's δ = 1e-3 at 1 kHz loses this corner
    scd = load("disturbance", ["sim.duration=6"])
    win = disturbance_windows(scd.disturbances, 6.0)
    states_figure(tmp_path / "s.png", "states", ok, None, win)
    control_figure(tmp_path / "u.png", "control", ok, None)
    overlay_figure(tmp_path / "o.png", "overlay", [("nominal", ok), ("all × 0.75", fell)])
    overlay_figure(tmp_path / "o1.png", "overlay", [("nominal", ok)])
    for name in ("s", "u", "o", "o1"):
        p = tmp_path / f"{name}.png"
        assert p.stat().st_size > 20_000 and dpi(p) >= 150
    # the fallen run adds a right-hand column: a wider figure at the same dpi
    assert Image.open(tmp_path / "o.png").size[0] > Image.open(tmp_path / "o1.png").size[0]


def test_sweep_figures_have_units_and_150_dpi(tmp_path):
    sc = load("robustness")
    rows = [{"success": i % 5 != 0, "max_abs_phi_deg": 3.0 + 0.1 * i, "position_settling_time": 4.0 + i * 0.1,
             "phi_settling_time": 3.0, **{n: 0.1 * (1 + 0.01 * i) for n in sc.sweep.names}} for i in range(12)]
    paths = write_figures(rows, sc.sweep, tmp_path)
    assert [p.name for p in paths] == ["histograms.png", "success_over_parameters.png"]
    assert all(p.stat().st_size > 20_000 and dpi(p) >= 150 for p in paths)


@pytest.fixture
def kept_figures(monkeypatch):
    """The figures a function draws, kept open (their ``close`` is a no-op) for inspection."""
    plt = pyplot()
    plt.close("all")
    monkeypatch.setattr(plt, "close", lambda *a, **k: None)
    yield lambda: [plt.figure(n) for n in plt.get_fignums()]
    monkeypatch.undo()
    plt.close("all")


def line_colours(ax):
    from matplotlib.colors import to_hex

    return {to_hex(line.get_color()) for line in ax.get_lines() if len(line.get_xdata()) > 2}


def test_the_torque_figure_shows_the_kick_on_one_range_and_zooms_in_an_inset(tmp_path, kept_figures):
    from mip_mj.report.runs import linear_run

    sc = load("tracking", ["sim.duration=3"])
    tr = simulate(sc)
    control_figure(tmp_path / "u.png", "control", tr, linear_run(sc))
    (fig,) = kept_figures()
    a, b = [ax for ax in fig.axes if ax.get_ylabel().startswith("T")]
    assert a.get_ylim() == b.get_ylim()  # one range for both panels
    lo, hi = a.get_ylim()
    assert lo <= tr.u.min() and hi >= tr.u.max()  # the step's kick is drawn, not an annotation
    insets = [child for ax in (a, b) for child in ax.child_axes]
    assert len(insets) == 2 and all(ax.get_ylim()[1] - ax.get_ylim()[0] < 0.2 * (hi - lo) for ax in insets)


def test_a_curve_hidden_under_the_other_states_the_gap_and_colours_mean_one_thing(tmp_path, kept_figures):
    from matplotlib.colors import to_hex

    from mip_mj.plotting import LINEAR, ROBOT
    from mip_mj.report.runs import linear_run

    sc = load("tracking", ["sim.duration=3"])
    tr = simulate(sc)
    states_figure(tmp_path / "s.png", "states", tr, linear_run(sc))
    h2_alone = simulate(load("tracking", ["sim.duration=3", "controller.name=h2", "controller.params={}"]))
    overlay_figure(tmp_path / "o.png", "overlay", [("H₂-SMC", tr), ("H₂ alone", h2_alone)], linear_run(sc))
    states, overlay = kept_figures()
    gaps = [t.get_text() for ax in states.axes for t in ax.texts if "max |MuJoCo − linear|" in t.get_text()]
    assert len(gaps) == 6
    robot, linear = to_hex(ROBOT["color"]), to_hex(LINEAR["color"])
    assert all(line_colours(ax) == {robot, linear} for ax in states.axes)
    x_panel = overlay.axes[0]
    colours = [to_hex(line.get_color()) for line in x_panel.get_lines()]
    assert colours[0] == robot and colours[-1] == linear  # the featured run, the linear model
    assert all(c not in (robot, linear) for c in colours[1:-1])  # any other run: neither


def test_sweep_histograms_draw_the_p95_and_its_threshold_under_a_plain_title(tmp_path, kept_figures):
    sc = load("robustness")
    rows = [{"success": True, "max_abs_phi_deg": 3.0 + 0.1 * i, "position_settling_time": 4.0 + i * 0.1,
             "phi_settling_time": 3.0, **{n: 0.1 for n in sc.sweep.names}} for i in range(12)]
    write_figures(rows, sc.sweep, tmp_path)
    hist = kept_figures()[0]
    for ax, limit in zip(hist.axes, (sc.sweep.max_p95_settling_time, sc.sweep.max_p95_abs_phi_deg), strict=True):
        labels = ax.get_legend_handles_labels()[1]
        assert "p95 of the episodes" in labels and f"threshold on the p95 ({limit:g})" in labels
        assert ax.get_title().startswith(("settling time:", "largest tilt:"))


def test_the_search_legend_covers_no_point(tmp_path, kept_figures):
    from mip_mj.falsify.outputs import convergence_figure
    from mip_mj.falsify.search import Search, space_of

    sc = load("robustness")
    rows = [{"index": i, "margin": m, "status": "ok", "success": m >= 0} for i, m in enumerate((0.9, 0.5, -0.2, 0.8))]
    result = Search(space=space_of(sc), budget=4, seed=0, scenario=sc, rows=rows)
    convergence_figure(result, tmp_path / "c.png", "search")
    (fig,) = kept_figures()
    ax = fig.axes[0]
    fig.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    assert legend.y1 <= ax.get_window_extent().y0  # below the axes, where no point is


FIGURE_PROCESS = """
import os, threading, time
from mip_mj.figure_process import FigureProcess

def where():
    return os.getpid()

def full():
    raise OSError(28, "No space left on device", "convergence.png")

f = FigureProcess()
print(f.draw(where) != os.getpid())  # drawn by the process forked ahead
try:
    f.draw(full)
except OSError as e:
    print(e.errno, e.filename)
t = time.perf_counter()
f.close()
print(f.proc.exitcode == 0 and time.perf_counter() - t < 5)  # its pipe closing ends it
threading.Thread(target=time.sleep, args=(30,), daemon=True).start()
g = FigureProcess()  # a thread running: no fork, drawn here
print(g.proc is None and g.draw(where) == os.getpid())
"""


def test_a_figure_process_draws_ahead_and_hands_back_its_errors():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", FIGURE_PROCESS], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:4] == ["True", "28 convergence.png", "True", "True"], r.stdout + r.stderr
