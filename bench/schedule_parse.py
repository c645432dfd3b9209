"""``propagate`` reading a large schedule: wall time and peak RSS, YAML against CSV.

    .venv/bin/python bench/schedule_parse.py                 # 200 000 rows, 3 repeats
    .venv/bin/python bench/schedule_parse.py --rows 20000 --repeats 1 --code /tmp/old

Writes one schedule of ``--rows`` commands (a thruster command every millisecond, as
``yaml.safe_dump`` writes a list of mappings, and the same rows as CSV), then runs the
``propagate`` console script on each for 1 s of simulated time (so the figures are the
reading of the commands, not the integration) and prints the medians of wall time and
peak RSS of the process. Baseline in the same run: ``propagate`` with no schedule.
No ROS communication, so no DDS settings.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

PROPAGATE = Path(sys.executable).with_name("propagate")
NAMES = ["thruster_yaw_pos", "thruster_yaw_neg", "thruster_pitch_pos", "thruster_pitch_neg"]


def write_schedules(folder: Path, rows: int) -> tuple[Path, Path]:
    """The two files, written row by row: this process stays small, since a child's peak
    RSS (what is measured) starts from its parent's at fork."""
    yaml_path, csv_path = folder / "commands.yaml", folder / "commands.csv"
    with open(yaml_path, "w", encoding="utf-8") as y, open(csv_path, "w", encoding="utf-8") as c:
        c.write("t,frame_id,fx,fy,fz,tx,ty,tz\n")
        for k in range(rows):
            t, name, fx = k / 1000.0, NAMES[k % 4], 0.2 * (k % 3)
            y.write(f"- force:\n  - {fx!r}\n  - 0.0\n  - 0.0\n  frame_id: {name}\n  t: {t!r}\n")
            c.write(f"{t!r},{name},{fx!r},0,0,0,0,0\n")
    with open(yaml_path, encoding="utf-8") as y:  # the format yaml.safe_dump writes
        assert yaml.safe_load(y.read(400).rsplit("- force", 1)[0])[0]["t"] == 0.0
    return yaml_path, csv_path


def one_run(commands: Path | None, code: str | None) -> tuple[float, float]:
    """(wall s, peak RSS MiB) of one propagate process (of the checkout ``code`` if given,
    e.g. an older version unpacked with ``git archive``)."""
    args = [str(PROPAGATE), "--duration", "1", "--quiet"]
    env = None
    if code is not None:
        args[0:1] = [sys.executable, "-m", "sdf_rotation_ros.tools.propagate"]
        env = {**os.environ, "PYTHONPATH": code}
    if commands is not None:
        args += ["--commands", str(commands)]
    t0 = time.perf_counter()
    # cwd elsewhere: "python -m" puts the cwd first on sys.path, before PYTHONPATH
    proc = subprocess.Popen(args, env=env, cwd=tempfile.gettempdir())
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        sys.exit(f"propagate failed with status {status}")
    return wall, usage.ru_maxrss / 1024


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--code", help="run propagate from this source tree (PYTHONPATH)")
    ap.add_argument("--only", choices=("YAML", "CSV"), help="one format only")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        yaml_path, csv_path = write_schedules(Path(tmp), args.rows)
        print(f"{args.rows} rows: YAML {yaml_path.stat().st_size / 1e6:.1f} MB, "
              f"CSV {csv_path.stat().st_size / 1e6:.1f} MB; medians of {args.repeats}")
        for name, path in (("no schedule", None), ("YAML", yaml_path), ("CSV", csv_path)):
            if args.only and name not in (args.only, "no schedule"):
                continue
            runs = [one_run(path, args.code) for _ in range(args.repeats)]
            walls = [w for w, _ in runs]
            rss = [r for _, r in runs]
            print(f"{name:12s} wall {statistics.median(walls):7.2f} s "
                  f"({', '.join(f'{w:.2f}' for w in walls)})  "
                  f"peak RSS {statistics.median(rss):7.1f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
