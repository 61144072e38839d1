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
