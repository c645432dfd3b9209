"""plot learns campaigns: a montecarlo runs.parquet gives a histogram and a scatter."""

from __future__ import annotations

import numpy as np
import pytest

from sdf_rotation_ros.tools import plot, plot_campaign

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


def _table(path, n=50, target=True):
    rng = np.random.default_rng(3)
    x = rng.normal(size=n)
    cols = {"run": list(range(n)), "propagator": ["simulator"] * n, "redraws": [0] * n,
            "final_qx": [0.0] * n, "final_qy": [0.0] * n, "final_qz": [0.0] * n,
            "final_qw": [1.0] * n, "final_wx": list(0.1 * x), "final_wy": [0.0] * n,
            "final_wz": [0.0] * n, "max_rate": list(np.abs(x)), "fault": [""] * n,
            "inertia[0]": list(8.0 + x), "inertia[4]": list(rng.normal(size=n))}
    if target:
        cols["pointing_error_final"] = list(np.abs(x) * 1e-3)
        cols["pointing_error_max"] = list(1e-3 * (x + 4.0))  # grows with inertia[0]
    pq.write_table(pa.table(cols), path)


def test_plot_draws_a_campaign_table(tmp_path, capsys):
    _table(tmp_path / "runs.parquet")
    assert plot.main([str(tmp_path / "runs.parquet"), "--output", str(tmp_path / "f")]) == 0
    out = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[1] for p in out] == [
        "campaign_pointing_error.png", "campaign_pointing_error_max_vs_inertia_0.png"]
    for p in out:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    # --campaign DIR, another metric; the dispersed columns are found
    assert plot.main(["--campaign", str(tmp_path), "--output", str(tmp_path / "g"),
                      "--metric", "max_rate"]) == 0
    cols = plot_campaign.load(str(tmp_path))
    assert plot_campaign.dispersed_columns(cols) == ["inertia[0]", "inertia[4]"]
    # the default x is the dispersed column that explains the metric
    assert plot_campaign.most_correlated(cols, "final_wx", ["inertia[4]", "inertia[0]"]) \
        == "inertia[0]"


def test_plot_campaign_bad_input(tmp_path, capsys):
    _table(tmp_path / "runs.parquet", target=False)
    assert plot.main([str(tmp_path / "runs.parquet"), "--output", str(tmp_path),
                      "--against", "nothing"]) == 2
    assert "no column 'nothing'" in capsys.readouterr().err
    (tmp_path / "bad.parquet").write_text("not parquet")
    assert plot.main([str(tmp_path / "bad.parquet")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
