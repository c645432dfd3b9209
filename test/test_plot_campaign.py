"""plot learns campaigns: a montecarlo runs.parquet gives a histogram and a scatter."""

from __future__ import annotations

import numpy as np
import pytest

from sdf_rotation_ros.montecarlo import figures
from sdf_rotation_ros.tools import plot

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


UNITS = {"final_wx_rad_s": "rad/s", "final_wy_rad_s": "rad/s", "final_wz_rad_s": "rad/s",
         "max_rate_rad_s": "rad/s", "pointing_error_final_rad": "rad",
         "pointing_error_max_rad": "rad", "inertia[0]": "kg m^2", "inertia[4]": "kg m^2"}


def _table(path, n=50, target=True, version=b"2"):
    """A campaign table of the schema montecarlo writes (units in the names and in each
    field's metadata; ``version`` None: no schema version, as before issue 19)."""
    rng = np.random.default_rng(3)
    x = rng.normal(size=n)
    cols = {"run": list(range(n)), "propagator": ["simulator"] * n, "redraws": [0] * n,
            "final_qx": [0.0] * n, "final_qy": [0.0] * n, "final_qz": [0.0] * n,
            "final_qw": [1.0] * n, "final_wx_rad_s": list(0.1 * x), "final_wy_rad_s": [0.0] * n,
            "final_wz_rad_s": [0.0] * n, "max_rate_rad_s": list(np.abs(x)), "fault": [""] * n,
            "inertia[0]": list(8.0 + x), "inertia[4]": list(rng.normal(size=n))}
    if target:
        cols["pointing_error_final_rad"] = list(np.abs(x) * 1e-3)
        cols["pointing_error_max_rad"] = list(1e-3 * (x + 4.0))  # grows with inertia[0]
    table = pa.table(cols)
    fields = [f.with_metadata({"unit": UNITS.get(f.name, "")}) for f in table.schema]
    schema = pa.schema(fields, metadata=None if version is None else
                       {b"sdf_rotation_ros.runs_schema": version})
    pq.write_table(table.cast(schema), path)


def test_plot_draws_a_campaign_table(tmp_path, capsys):
    _table(tmp_path / "runs.parquet")
    assert plot.main([str(tmp_path / "runs.parquet"), "--output", str(tmp_path / "f")]) == 0
    out = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[1] for p in out] == [
        "campaign_pointing_error.png", "campaign_pointing_error_max_rad_vs_inertia_0.png"]
    for p in out:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    # --campaign DIR, another metric; the dispersed columns are found
    assert plot.main(["--campaign", str(tmp_path), "--output", str(tmp_path / "g"),
                      "--metric", "max_rate_rad_s"]) == 0
    cols, units = figures.load(str(tmp_path))
    assert figures.dispersed_columns(cols) == ["inertia[0]", "inertia[4]"]
    assert units["inertia[0]"] == "kg m^2" and units["pointing_error_max_rad"] == "rad"
    # the default x is the dispersed column that explains the metric
    assert figures.most_correlated(cols, "final_wx_rad_s", ["inertia[4]", "inertia[0]"]) \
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


def _drawn(monkeypatch):
    """The figures ``savefig`` is asked to write, by file name (still written)."""
    from matplotlib.figure import Figure

    seen = {}
    real = Figure.savefig

    def savefig(self, path, *a, **k):
        seen[str(path).rsplit("/", 1)[-1]] = self
        return real(self, path, *a, **k)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return seen


@pytest.mark.parametrize("target", [True, False])
def test_every_axis_carries_the_unit_of_its_column(tmp_path, capsys, monkeypatch, target):
    """One unit per quantity, the table's (issue 19: the histogram was in degrees, the
    scatter's y in radians without a unit): rad for angles, rad/s for rates."""
    _table(tmp_path / "runs.parquet", target=target)
    seen = _drawn(monkeypatch)
    assert plot.main([str(tmp_path / "runs.parquet"), "--output", str(tmp_path / "f")]) == 0
    cols, _ = figures.load(str(tmp_path))
    hist = seen.pop("campaign_pointing_error.png").axes[0]
    (scat,) = (f.axes[0] for f in seen.values())
    if target:
        v, unit = cols["pointing_error_final_rad"], "rad"
        assert hist.get_xlabel() == "final pointing error [rad]"
        assert scat.get_ylabel() == "pointing_error_max_rad [rad]"
    else:
        v, unit = np.abs(cols["final_wx_rad_s"]), "rad/s"
        assert hist.get_xlabel().startswith("final |omega_B|")
        assert hist.get_xlabel().endswith("[rad/s]")
        assert scat.get_ylabel() == "max_rate_rad_s [rad/s]"
    assert hist.get_ylabel() == "runs [-]"
    assert scat.get_xlabel() == "inertia[0] [kg m^2]"
    # the lines drawn are the column's statistics in the column's unit, not converted
    mean_line, p99_line = hist.get_lines()
    assert mean_line.get_xdata()[0] == pytest.approx(float(np.mean(v)), rel=1e-12)
    assert p99_line.get_xdata()[0] == pytest.approx(float(np.percentile(v, 99)), rel=1e-12)
    assert hist.get_legend().get_texts()[0].get_text() == f"mean {np.mean(v):.4g} {unit}"
    # the scatter's points are the table's values
    x, y = scat.collections[0].get_offsets().T
    metric = "pointing_error_max_rad" if target else "max_rate_rad_s"
    assert np.array_equal(x, cols["inertia[0]"]) and np.array_equal(y, cols[metric])


def test_a_table_without_units_is_refused_in_one_line(tmp_path, capsys):
    """A table written before issue 19 (no schema version, unit-less names) is not drawn
    with units it does not carry."""
    _table(tmp_path / "runs.parquet", version=None)
    assert plot.main([str(tmp_path / "runs.parquet"), "--output", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a table of schema version '1', not '2'" in err, err
    assert not (tmp_path / "f").exists()
