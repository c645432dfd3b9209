"""The documentation's runnable command blocks, run as a user reads them.

Each test takes a named block's commands from its page (``docs_command``), runs them with
bash in a temporary directory holding the repository's ``config/``, ``examples/`` and
``.venv/`` (what the page sends to ``/tmp/…`` goes there too), and checks what the page
says they give: the figures it shows, the CSV it describes, the command line montecarlo
prints. The blocks that cannot run here
(a long-running node, a second machine) say why on their page (``# not run: …``).

ROS-free (conftest.CPU_ONLY_FILES): propagate, plot, montecarlo --export-run and the
scenario runner need no DDS.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from docs_helpers import DOCS, ROOT, docs_command

from reference import CASES, attitude_errors, hp_reference, load_csv

PNG = b"\x89PNG\r\n\x1a\n"


def run_block(name: str, tmp_path: Path) -> tuple[str, subprocess.CompletedProcess[str]]:
    """The block's commands run as written, in a directory that has the repository's
    ``config/``, ``examples/`` and ``.venv/`` (what the page's relative paths name) and
    nothing else, so ``./sdf_figures`` is made there; ``/tmp/…`` goes into ``tmp_path``."""
    commands = docs_command(name).replace("/tmp/", f"{tmp_path}/")
    for part in ("config", "examples", ".venv", "docs"):  # docs too: a run must not write there
        (tmp_path / part).symlink_to(ROOT / part)
    env = dict(os.environ, MPLBACKEND="Agg", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    before, status = docs_snapshot(), docs_git_status()
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", commands], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, f"{name} failed:\n{commands}\n{proc.stdout}\n{proc.stderr}"
    # before: `plot … --output docs` in an example rewrote the committed figures
    assert docs_snapshot() == before, f"{name} wrote into docs/"
    assert docs_git_status() == status, f"{name} changed docs/"
    return commands, proc


def docs_snapshot() -> dict[str, tuple[int, int]]:
    """Size and mtime of every file directly in docs/ (where the committed figures are)."""
    return {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in DOCS.iterdir()}


def docs_git_status() -> str | None:
    """``git status`` of docs/; None when the tree is no checkout (a git archive)."""
    r = subprocess.run(["git", "status", "--porcelain", "--", "docs"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60, check=False)
    return r.stdout if r.returncode == 0 else None


def images_after(page: str, name: str) -> list[str]:
    """The file names of the figures the page shows right after block ``name``."""
    text = (DOCS / page).read_text(encoding="utf-8")
    after = text[text.index(f":name: {name}"):]
    after = after[after.index("```", after.index("\n")) + 3:]
    shown = []
    for line in after.lstrip("\n").split("\n"):
        m = re.match(r"!\[[^\]]*\]\(([^)]+)\)", line)
        if not m:
            break
        shown.append(Path(m.group(1)).name)
    return shown


def written_pngs(out: Path) -> list[str]:
    found = sorted(p.name for p in out.glob("*.png"))
    for name in found:
        assert (out / name).read_bytes()[:8] == PNG, name
    return found


def test_the_tour_propagates_and_plots(tmp_path: Path) -> None:
    """getting_started.md step 4: the offline run writes a bag and plot draws its four
    figures, the body rates among them (the one the tour shows)."""
    run_block("cmd-tour-propagate-plot", tmp_path)
    assert (tmp_path / "sdf_figures" / "tour_bag" / "metadata.yaml").is_file()
    figures = written_pngs(tmp_path / "sdf_figures")
    assert len(figures) == 4 and any(f.endswith("_rates.png") for f in figures), figures


def test_the_example_run_makes_the_figures_the_page_shows(tmp_path: Path) -> None:
    """recording.md: the example run and plot write exactly the four figures shown
    below the command, under the names shown."""
    run_block("cmd-example-thruster-burns", tmp_path)
    shown = images_after("guide/recording.md", "cmd-example-thruster-burns")
    assert len(shown) == 4
    assert written_pngs(tmp_path / "sdf_figures") == sorted(shown)
    assert all((DOCS / s).is_file() for s in shown)


def test_the_microsat_run_makes_the_device_figures_the_page_shows(tmp_path: Path) -> None:
    """recording.md: the microsat wheel run's device figures are those the page shows
    (with the four state figures beside them)."""
    run_block("cmd-example-microsat-wheels", tmp_path)
    shown = images_after("guide/recording.md", "cmd-example-microsat-wheels")
    assert len(shown) == 4
    written = written_pngs(tmp_path / "sdf_figures")
    assert set(shown) <= set(written), (shown, written)
    assert all((DOCS / s).is_file() for s in shown)


def test_the_shipped_scenario_runs_and_plots(tmp_path: Path) -> None:
    """recording.md, scenario runner: the scenario the package ships is the test suite's
    c_dzhanibekov case; its CSV agrees with an independent DOP853 integration within the
    accuracy the physics page gives for RK4 (3.2e-8 rad; the tests allow 3x), and plot
    draws it with the scenario's inertia."""
    shipped = json.loads((ROOT / "examples" / "scenarios" / "c_dzhanibekov.json").read_text())
    assert shipped["name"] == "c_dzhanibekov"
    assert {k: v for k, v in shipped.items() if k not in ("name", "description")} == \
        CASES["c_dzhanibekov"]
    run_block("cmd-scenario-plot", tmp_path)
    header, rows = load_csv(tmp_path / "c_dzhanibekov.csv")
    assert header == ["t", "qw", "qx", "qy", "qz", "wx", "wy", "wz"]
    ref = hp_reference("c_dzhanibekov")
    assert rows.shape == ref.shape
    assert np.max(attitude_errors(rows[:, 1:5], ref[:, 1:5])) < 3 * 3.2e-8
    assert len(written_pngs(tmp_path / "c_dzhanibekov_figs")) == 3  # attitude, rates, invariants


def test_export_run_prints_the_propagate_line_the_page_gives(tmp_path: Path) -> None:
    """montecarlo.md, Determinism: --export-run writes the run's files and prints the
    propagate line that the page's second command is (plus its --csv)."""
    commands, proc = run_block("cmd-campaign-export-run", tmp_path)
    run17 = tmp_path / "run17"
    assert (run17 / "params.yaml").is_file() and (run17 / "commands.yaml").is_file()
    printed = re.search(r"run 17: (propagate .*)", proc.stdout).group(1).strip()
    documented = " ".join(commands.split("\n", 1)[1].replace("\\\n", " ").split())
    assert documented.removeprefix(".venv/bin/").startswith(printed), (printed, documented)
    header, rows = load_csv(tmp_path / "run17.csv")
    assert header[:8] == ["t", "qw", "qx", "qy", "qz", "wx", "wy", "wz"]
    assert rows[-1, 0] == 30.0 and np.all(np.isfinite(rows))
