"""The report runs end to end on a short configuration and holds every Table 2 row."""

import re

from mip_mj import report
from mip_mj.report.responses import TABLE2_ROWS


def test_report_quick(tmp_path):
    numbers = report.build(tmp_path, quick=True)
    md = (tmp_path / "report.md").read_text()
    for _, label in TABLE2_ROWS:
        row = next(line for line in md.splitlines() if line.startswith(f"| {label} |"))
        cells = row.strip("|").split("|")
        assert len(cells) == 7
        # every cell: a computed value, then the paper's in parentheses
        assert all(re.search(r"\(.+\)", c) for c in cells[1:]), row
    assert "SMC alone" in md and "10.9719" in md and "12.1669" in md
    for fig in ("fig4_smc_states", "fig5_smc_control", "fig6_h2smc_states", "fig7_h2smc_control",
                "fig8_uncertainty", "fig9_disturbance"):
        assert (tmp_path / f"{fig}.png").stat().st_size > 10_000
        assert f"({fig}.png)" in md
    # the numbers are computed: the H2 gain is the paper's within 1e-3, Table 2 from the metrics
    assert abs(numbers["K"][0][4] - (-5.3592)) < 1e-3
    assert set(numbers["table2"]) == {"ibsmc", "optimal_smc", "h2smc", "h2smc_paper", "h2", "smc"}
    assert all(0 <= k <= 4 for k in numbers["table2_ordering_kept"].values()) and "Ranking, fastest first" in md
    # the sampled-data section: predicted beside observed, on the quick subset of corners
    paper, default = numbers["sampling"]["paper"], numbers["sampling"]["default"]
    assert paper["corners"] == 4 and paper["predicted_failing"] >= 1
    assert default["predicted_failing"] == 0 and default["counts"]["holds"] == 4
    assert paper["agree"] == 4, paper
    assert "Sampled-data design on the 256 corners" in md
    assert numbers["fig8"]["runs"]["nominal"] == "ok"
