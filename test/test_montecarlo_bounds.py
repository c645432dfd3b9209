"""Monte Carlo draws meet the device bounds (issue 19): montecarlo/draw.py validates each
draw through build_config, so a dispersion that reaches an absurd value is redrawn (and
counted), and one that can never pass fails the campaign in one line; before, a draw of
``cross_boresight_noise`` 1e300 was accepted and killed the worker at the first tracker
sample (QuaternionError)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sdf_rotation_ros.montecarlo import runner
from sdf_rotation_ros.montecarlo.campaign import load_campaign
from sdf_rotation_ros.montecarlo.draw import DrawError, draw_run, run_rng
from sdf_rotation_ros.tools import montecarlo

pytest.importorskip("pyarrow")

REPO = Path(__file__).resolve().parents[1]
MICRO = REPO / "config" / "microsat.yaml"
KEY = "star_trackers.star_tracker.cross_boresight_noise"
NOMINAL = 9.7e-6  # config/microsat.yaml
BOUND = 0.1  # MAX_ANGLE_NOISE_RAD


def campaign(tmp: Path, sigma: float, runs: int, extra: str = "") -> Path:
    path = tmp / "c.yaml"
    path.write_text(f"params_file: {MICRO}\nduration: 0.3\nruns: {runs}\nseed: 5\n"
                    f"sensor_seeds: fixed\n{extra}dispersions:\n"
                    f"  - {{parameter: {KEY}, distribution: normal, sigma: {sigma:.1e}}}\n")
    return path


def test_a_huge_sigma_fails_the_campaign_in_one_line_not_a_worker(tmp_path, capsys):
    path = campaign(tmp_path, 1e300, 4, "max_redraws: 20\n")
    with pytest.raises(DrawError, match=f"no valid draw in 21 tries.*{KEY}"):
        draw_run(load_campaign(str(path)), 0)
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(tmp_path / "o"),
                            "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("montecarlo: error: run 0: no valid draw") and KEY in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_draws_beyond_the_bound_are_redrawn_and_counted(tmp_path):
    """sigma 0.08 rad: a draw is taken when 0 <= x <= 0.1 (P ~ 0.39); the redraws equal an
    independent count from the same stream (one normal per attempt, sensor seeds fixed)."""
    runs = 60
    c = load_campaign(str(campaign(tmp_path, 0.08, runs, "max_redraws: 200\n")))
    draws = [draw_run(c, i) for i in range(runs)]
    total = 0
    for d in draws:
        x = d.config.star_trackers[0].cross_boresight_noise
        assert 0.0 <= x <= BOUND
        rng, refused = run_rng(5, d.index), 0
        while not 0.0 <= NOMINAL + 0.08 * rng.standard_normal(1)[0] <= BOUND:
            refused += 1
        assert d.redraws == refused
        total += refused
    assert total > 0
    above = sum(1 for d in draws if d.redraws)  # some runs drew beyond 0.1 first
    assert above > 0
    # a run with the largest accepted noise runs to the end with finite results
    big = max(draws, key=lambda d: d.config.star_trackers[0].cross_boresight_noise)
    row = runner.run_batch(c, [big.index])[0].row
    assert row["redraws"] == big.redraws
    numbers = [v for v in row.values() if isinstance(v, float)]
    assert numbers and not any(math.isinf(v) for v in numbers), row  # NaN: not applicable
