"""The examples of the README and of the documentation pages (docs/, where the README's
sections moved in issue 21) as a new user runs them (issue 19, "what a new user trips
over").

- Every node start is shown both ways, ``scripts/run_sim.sh ARGS`` (no ROS install) and
  ``ros2 run sdf_rotation_ros attitude_sim --ros-args ARGS``, with the same arguments, and
  ``scripts/run_sim.sh`` hands the node exactly what ``ros2 run`` would (checked on a copy
  of the script with a stand-in node that prints its arguments: no set-up is run).
- No example writes into ``docs/``: the output paths of every command point elsewhere
  (the page blocks run as written leave ``docs/`` untouched: test_docs_commands.py
  checks it on each block it runs, the two ``plot`` examples among them). The figures
  there are made by ``scripts/make_figures.sh``: exactly the committed ones, which are
  exactly the ones the README and the pages show.
"""

from __future__ import annotations

import collections
import itertools
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
sys.path.insert(0, str(Path(__file__).resolve().parent))
import docs_helpers  # noqa: E402  (the pages' command blocks, as test_docs.py reads them)

PAGES = docs_helpers.pages()
NODE = ["ros2", "run", "sdf_rotation_ros", "attitude_sim"]
DEFAULT_PARAMS = "config/attitude_sim.yaml"  # what run_sim.sh adds without a --params-file


def bash_blocks(text: str) -> list[str]:
    """The ```bash blocks of ``text``, dedented (some sit in list items)."""
    blocks = re.findall(r"^([ \t]*)```bash\n(.*?)^[ \t]*```", text, re.MULTILINE | re.DOTALL)
    return ["\n".join(line[len(indent):] for line in body.splitlines())
            for indent, body in blocks]


def _split_comment(line: str) -> tuple[str, str]:
    """(code, comment) of a shell line: the comment starts at an unquoted ``#`` at the
    start or after a blank."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            quote = None if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i], line[i + 1:]
    return line, ""


def _uncomment(text: str) -> str:
    """A comment's text, less a leading ``with ROS:`` / ``or:``."""
    return re.sub(r"^\s*(with ROS:|or:)\s*", "", text).strip()


def command_lines(block: str) -> list[tuple[str, bool]]:
    """(command, in a comment) of a block: continuation lines joined; a comment that goes
    on over ``#`` lines (``… \\`` then ``#   …``) joined too."""
    out: list[tuple[str, bool]] = []
    pending: tuple[str, bool] | None = None
    for raw in block.splitlines():
        code, comment = _split_comment(raw.strip())
        parts = [(code.strip(), False)] if code.strip() else []
        if comment.strip():
            parts.append((_uncomment(comment), True))
        for part, commented in parts:
            text = part
            if pending is not None and pending[1] == commented:
                text = f"{pending[0]} {part}"
                pending = None
            if text.endswith("\\"):
                pending = (text[:-1].rstrip(), commented)
            else:
                out.append((text, commented))
    if pending is not None:
        out.append(pending)
    return out


def _tokens(text: str) -> list[str] | None:
    try:
        tokens = shlex.split(text)
    except ValueError:  # prose in a comment ("don't")
        return None
    return tokens[:-1] if tokens and tokens[-1] == "&" else tokens


def node_starts(block: str) -> tuple[list[tuple[str, ...]], list[tuple[str, ...]]]:
    """The arguments of each ``scripts/run_sim.sh`` start (with the default params file it
    adds when none is given) and of each ``ros2 run … attitude_sim`` start of ``block``."""
    run_sim, ros2 = [], []
    for text, _ in command_lines(block):
        tokens = _tokens(text)
        if not tokens:
            continue
        if tokens[0] == "scripts/run_sim.sh":
            args = tokens[1:]
            if "--params-file" not in args:
                args = ["--params-file", DEFAULT_PARAMS, *args]
            run_sim.append(tuple(args))
        elif tokens[:4] == NODE:
            rest = tokens[4:]
            ros2.append(tuple(rest[rest.index("--ros-args") + 1:] if "--ros-args" in rest
                              else rest))
    return run_sim, ros2


def test_the_parser_reads_both_forms():
    block = ("scripts/run_sim.sh --params-file a.yaml \\\n  -p \"x:=[1, 2]\" &\n"
             "# with ROS: ros2 run sdf_rotation_ros attitude_sim --ros-args \\\n"
             "#   --params-file a.yaml -p \"x:=[1, 2]\" &\n"
             "scripts/run_sim.sh      # with ROS: ros2 run sdf_rotation_ros attitude_sim "
             "--ros-args --params-file config/attitude_sim.yaml\n"
             "python3 x.py   # don't\n")
    assert node_starts(block) == (
        [("--params-file", "a.yaml", "-p", "x:=[1, 2]"), ("--params-file", DEFAULT_PARAMS)],
        [("--params-file", "a.yaml", "-p", "x:=[1, 2]"), ("--params-file", DEFAULT_PARAMS)])


def example_blocks() -> list[str]:
    """Every example block a user reads: the README's ```bash blocks and each page's
    command blocks (their commands without the ``$`` prompt; a block's ``# not run:``
    reason is a comment the parser skips)."""
    blocks = bash_blocks(README)
    for b in docs_helpers.all_command_blocks():
        text = docs_helpers.commands(b) if any(line.startswith("$ ") for line in
                                               b.text.splitlines()) else b.text
        blocks.append(text)
    return blocks


def _example_blocks() -> list[str]:
    """The example blocks that start the node (not the ROS install's own set-up, which
    builds and starts it with colcon)."""
    return [b for b in example_blocks() if any(node_starts(b)) and "colcon build" not in b]


def test_every_node_start_is_shown_for_both_paths():
    # before: the CCSDS and UART examples started the node with ros2 run only, and the
    # controller example with run_sim.sh only ("or ros2 run … attitude_sim")
    blocks = _example_blocks()
    assert len(blocks) >= 6
    for block in blocks:
        run_sim, ros2 = node_starts(block)
        assert run_sim, f"no scripts/run_sim.sh form in:\n{block}"
        assert collections.Counter(run_sim) == collections.Counter(ros2), \
            f"the two forms differ in:\n{block}"


@pytest.fixture
def fake_repo(tmp_path):
    """A copy of scripts/run_sim.sh in a tree whose set-up does nothing and whose
    ``attitude_sim`` prints its working directory and arguments, one a line."""
    repo = tmp_path / "repo"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy2(REPO / "scripts" / "run_sim.sh", repo / "scripts" / "run_sim.sh")
    (repo / "scripts" / "setup_env.sh").write_text("#!/bin/sh\nexit 0\n")
    (repo / ".venv" / "bin").mkdir(parents=True)
    (repo / ".venv" / "bin" / "attitude_sim").write_text(
        "#!/bin/sh\nprintf '%s\\n' \"$PWD\" \"$@\"\n")
    (repo / "config").mkdir()
    (repo / "config" / "attitude_sim.yaml").write_text("{}\n")
    for f in ("scripts/setup_env.sh", ".venv/bin/attitude_sim"):
        (repo / f).chmod(0o755)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    def run(args: list[str]) -> tuple[str, list[str]]:
        r = subprocess.run([str(repo / "scripts" / "run_sim.sh"), *args], cwd=elsewhere,
                           capture_output=True, text=True, timeout=60, check=False)
        assert r.returncode == 0, r.stderr
        cwd, *argv = r.stdout.splitlines()
        return cwd, argv

    run.repo, run.elsewhere = repo, elsewhere
    return run


def test_run_sim_hands_the_node_what_ros2_run_would(fake_repo):
    # before: it always put config/attitude_sim.yaml before the caller's file, so a file
    # naming other application points was refused (exit 2: "unknown parameters …
    # 'application_points.thruster_pitch_neg.orientation'"), where ros2 run took it; and it
    # ran from the repository root, so a relative --params-file was not the caller's
    run = fake_repo
    cwd, argv = run(["--params-file", "config/microsat.yaml", "-p", "ccsds_udp.enabled:=true"])
    assert Path(cwd) == run.elsewhere
    assert argv == ["--ros-args", "--params-file", "config/microsat.yaml",
                    "-p", "ccsds_udp.enabled:=true"]
    _, argv = run(["-p", "publish_rate:=50"])
    assert argv == ["--ros-args", "--params-file", str(run.repo / DEFAULT_PARAMS),
                    "-p", "publish_rate:=50"]
    _, argv = run(["-r", "__ns:=/sat1", "-p", "uart_devices:=[imu, star_tracker, wheels]"])
    assert argv == ["--ros-args", "--params-file", str(run.repo / DEFAULT_PARAMS),
                    "-r", "__ns:=/sat1", "-p", "uart_devices:=[imu, star_tracker, wheels]"]
    # each run_sim.sh start shown gives the node its ros2 run twin's arguments
    checked = 0
    for block in _example_blocks():
        for text, commented in command_lines(block):
            tokens = _tokens(text)
            if commented or not tokens or tokens[0] != "scripts/run_sim.sh":
                continue
            _, argv = run(tokens[1:])
            argv = [DEFAULT_PARAMS if a == str(run.repo / DEFAULT_PARAMS) else a for a in argv]
            assert tuple(argv[1:]) in node_starts(block)[1], (text, argv)
            checked += 1
    assert checked >= 7


OUTPUT_OPTIONS = ("--plot", "--output", "--out", "--csv", "-o")


def _outputs(block: str) -> list[str]:
    out = []
    for text, commented in command_lines(block):
        tokens = _tokens(text) or []
        if commented:
            continue
        out += [b for a, b in itertools.pairwise(tokens) if a in OUTPUT_OPTIONS]
    return out


def test_no_example_writes_into_docs():
    # before: the plot and --plot examples wrote into docs/, over the committed figures
    outputs = [o for b in example_blocks() for o in _outputs(b)]
    assert len(outputs) >= 10, outputs
    docs = (REPO / "docs").resolve()
    inside = [o for o in outputs
              if (REPO / o).resolve() == docs or docs in (REPO / o).resolve().parents]
    assert not inside, inside


def test_make_figures_makes_the_committed_figures_the_readme_shows():
    r = subprocess.run([str(REPO / "scripts" / "make_figures.sh"), "--list"],
                       capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stderr
    made = r.stdout.split()
    assert len(made) == len(set(made))
    shown = set(re.findall(r"\]\((docs/[^)\s]+\.png)\)", README))
    for page in PAGES:  # the pages' images, relative to the page
        for img in re.findall(r"!\[[^\]]*\]\(([^)\s]+\.png)\)", page.read_text()):
            shown.add(str((page.parent / img).resolve().relative_to(REPO.resolve())))
    committed = {str(p.relative_to(REPO)) for p in (REPO / "docs").glob("*.png")}
    assert set(made) == shown == committed
