"""The documentation site (docs/): it builds with warnings as errors and nitpicky
cross-references (scripts/build_docs.sh, the command the docs give), its internal links
resolve, its generated reference holds every parameter and console script as the code
defines them, every command block of its pages is run by a test or says why not, and no
page sends a user to ../shared.

ROS-free (conftest.CPU_ONLY_FILES): the build runs each console script with --help in a
subprocess; a ROS node is stopped at rclpy.init, before any DDS participant exists.
"""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
import yaml

from sdf_rotation_ros import config

sys.path.insert(0, str(Path(__file__).resolve().parent))
import docs_helpers
from docs_helpers import DOCS, ROOT, docs_command

sys.path.insert(0, str(DOCS / "_ext"))
import console_help
import params_reference


def build(src: Path, out: Path) -> subprocess.CompletedProcess[str]:
    """scripts/build_docs.sh on ``src`` into ``out``, .venv as it is."""
    env = dict(os.environ, SDF_DOCS_SKIP_SETUP="1", SDF_DOCS_OUT=str(out),
               SDF_DOCS_SRC=str(src), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run(["bash", "-c", docs_command("cmd-build-docs")], check=False, cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built once by the command docs/development/docs.md gives."""
    out = tmp_path_factory.mktemp("site")
    proc = build(DOCS, out)
    assert proc.returncode == 0, f"the docs build failed:\n{proc.stdout}\n{proc.stderr}"
    assert (out / "index.html").is_file()
    return out


class _Page(HTMLParser):
    """The ids, the links and the table rows (by id) of one HTML page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []
        self.rows: dict[str, list[str]] = {}
        self._row: str | None = None
        self._cell: list[str] | None = None
        self.pre: list[str] = []
        self._in_pre = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if a.get("name") and tag == "a":
            self.ids.add(a["name"])
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        if tag == "tr" and a.get("id"):
            self._row = a["id"]
            self.rows[self._row] = []
        if tag == "td" and self._row is not None:
            self._cell = []
        if tag == "pre":
            self._in_pre = True
            self.pre.append("")

    def handle_endtag(self, tag: str) -> None:
        if tag == "td" and self._row is not None and self._cell is not None:
            self.rows[self._row].append(" ".join("".join(self._cell).split()))
            self._cell = None
        if tag == "tr":
            self._row = None
        if tag == "pre":
            self._in_pre = False

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)
        if self._in_pre:
            self.pre[-1] += data


def parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def all_specs() -> list[config.ParamSpec]:
    """Every parameter of the table and of each kind of device, named ``<name>``."""
    return [*config.PARAMETERS,
            *(s for _list, specs_of in config.NAMED_DEVICES for s in specs_of("<name>")),
            *config.fault_specs("<name>")]


# --- the build -------------------------------------------------------------------------


def test_the_site_builds_with_warnings_as_errors(site: Path) -> None:
    """The build (-W -n) succeeded and wrote every page of docs/."""
    for page in docs_helpers.pages():
        if page.relative_to(DOCS).as_posix() == params_reference.PLAIN_PAGE:
            continue  # for code hosts; excluded from the site (its tables are on parameters)
        rel = page.relative_to(DOCS).with_suffix(".html")
        assert (site / rel).is_file(), f"{rel} was not built"
    flags = (ROOT / "scripts" / "build_docs.sh").read_text(encoding="utf-8")
    assert re.search(r"sphinx .*-W .*-n ", flags), "the build must keep -W and -n"


def test_every_internal_link_resolves(site: Path) -> None:
    """Every relative href of the built site names a file that exists and, with a
    #fragment, an id in it (the theme's links included)."""
    pages = {p: parse(p) for p in site.rglob("*.html")}
    broken = []
    for path, page in pages.items():
        for href in page.links:
            parts = urlsplit(href)
            if parts.scheme or parts.netloc or href.startswith("mailto:"):
                continue
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{path.relative_to(site)}: {href} (no such file)")
                continue
            frag = unquote(parts.fragment)
            if frag and target.suffix == ".html" and frag not in pages[target].ids:
                broken.append(f"{path.relative_to(site)}: {href} (no id {frag!r})")
    assert not broken, "broken internal links:\n" + "\n".join(broken)
    assert sum(len(p.links) for p in pages.values()) > 100  # the check saw the links


SMALL_INDEX = """# A small site

```{toctree}
target
linking
```
"""
TARGET_PAGE = "# Target\n\n## A heading\n\nText.\n"
GOOD_LINKS = """# Linking

[a page](target.md), [a heading](target.md#a-heading), {doc}`target`,
[this page's title](#linking).
"""
BROKEN_LINKS = {  # each kind of broken internal link, and what the build says of it
    "[a page](no_such_page.md)": "no_such_page",
    "[a heading](target.md#no-such-heading)": "no-such-heading",
    "{doc}`no_such_doc`": "no_such_doc",
    "{ref}`param-no_such_parameter`": "param-no_such_parameter",
    "[an anchor](#no-such-anchor)": "no-such-anchor",
}


def small_site(tmp_path: Path, linking: str) -> Path:
    """docs/conf.py and its extensions with three small pages of our own."""
    src = tmp_path / "docs"
    src.mkdir(parents=True)
    shutil.copy(DOCS / "conf.py", src)
    shutil.copytree(DOCS / "_ext", src / "_ext")
    shutil.copytree(DOCS / "_static", src / "_static")
    (src / "index.md").write_text(SMALL_INDEX, encoding="utf-8")
    (src / "target.md").write_text(TARGET_PAGE, encoding="utf-8")
    (src / "linking.md").write_text(linking, encoding="utf-8")
    return src


def test_a_broken_internal_link_fails_the_build(tmp_path: Path) -> None:
    """The docs' configuration turns each kind of broken internal link into a failed
    build naming it; the same site with good links only builds (the control)."""
    ok = build(small_site(tmp_path / "good", GOOD_LINKS), tmp_path / "good_out")
    assert ok.returncode == 0, ok.stderr
    page = GOOD_LINKS + "".join(f"\n{link}\n" for link in BROKEN_LINKS)
    bad = build(small_site(tmp_path / "bad", page), tmp_path / "bad_out")
    assert bad.returncode != 0
    warnings = [line for line in bad.stderr.splitlines() if "linking.md" in line]
    for link, name in BROKEN_LINKS.items():
        assert any(name in w for w in warnings), f"{link}: no warning in\n{bad.stderr}"


# --- the generated reference -----------------------------------------------------------


def test_every_parameter_is_in_the_generated_reference(site: Path) -> None:
    """Each parameter of config.PARAMETERS and of each device kind has its row, whose
    cells are the table's: type, default, unit, range, run-time settable, meaning."""
    rows = parse(site / "reference" / "parameters.html").rows
    for spec in all_specs():
        tid = params_reference.target_id(spec.name)
        assert tid in rows, f"{spec.name} is not in the parameter reference"
        name, _kind, default, unit, limits, runtime, meaning = rows[tid]
        assert name == spec.name
        assert meaning == " ".join(spec.description.split())
        assert unit == spec.unit
        assert runtime == ("no" if spec.read_only else "yes")
        if spec.range is not None:
            assert limits.startswith(f"[{spec.range[0]:g}, {spec.range[1]:g}]")
        if spec.constraints:
            assert " ".join(spec.constraints.split()) in limits
        if spec.default is None:
            assert default == "required"
        else:  # the shown default reads back (YAML) as the table's
            shown = default.removesuffix(" (follows physics_rate)")
            assert yaml.safe_load(shown) == spec.default, spec.name
    n_ids = sum(1 for tid in rows if tid.startswith("param-"))
    assert n_ids == len({params_reference.target_id(s.name) for s in all_specs()})


def test_the_reference_types_are_those_the_node_declares() -> None:
    """The Type column is the ROS type attitude_sim declares each parameter with."""
    from rcl_interfaces.msg import ParameterType

    from sdf_rotation_ros.ros.attitude_sim import _descriptor

    names = {getattr(ParameterType, n): n.removeprefix("PARAMETER_").lower()
             for n in dir(ParameterType) if n.startswith("PARAMETER_")}
    shown = {"bool": "bool", "integer": "integer", "double": "double", "string": "string",
             "double_array": "double[]", "string_array": "string[]"}
    for spec in all_specs():
        declared = names[_descriptor(spec).type]
        assert params_reference.ros_type(spec.default, spec.list_type) == shown[declared], \
            spec.name


def _help_in_process(target: str, args: list[str], capsys: pytest.CaptureFixture[str]
                     ) -> str:
    """What the tool's own main prints for ``args`` (its argparse, in this process)."""
    module = {"sdf_rotation_ros.entry:propagate": "sdf_rotation_ros.tools.propagate",
              "sdf_rotation_ros.entry:plot": "sdf_rotation_ros.tools.plot",
              "sdf_rotation_ros.entry:montecarlo": "sdf_rotation_ros.tools.montecarlo",
              "sdf_rotation_ros.entry:reindex": "sdf_rotation_ros.bags.reindex",
              "sdf_rotation_ros.entry:record": "sdf_rotation_ros.tools.record"}[target]
    import importlib

    main = importlib.import_module(module).main
    argv = ["record", *args] if module.endswith(".record") else args
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 0
    return capsys.readouterr().out


def test_every_console_script_has_its_help_in_the_reference(
        site: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Each command of setup.py (console_scripts and scripts) has its section; a command
    with options shows exactly what its argparse prints, a ROS node says it is one."""
    from importlib.metadata import entry_points

    installed = {ep.name: ep.value for ep in entry_points(group="console_scripts")
                 if ep.value.startswith("sdf_rotation_ros.")}  # what pip made of setup.py
    launchers = {p.name for p in (ROOT / "bin").iterdir()}
    scripts = dict(console_help.console_scripts())
    assert set(scripts) == set(installed) | launchers
    assert all(scripts[name] == value for name, value in installed.items())
    page = parse(site / "reference" / "console_scripts.html")
    raw = (site / "reference" / "console_scripts.html").read_text("utf-8")
    text = html.unescape(re.sub(r"<[^>]+>", "", raw))
    monkeypatch.setenv("COLUMNS", "88")
    nodes = {"attitude_sim", "attitude_monitor"}
    for name, target in scripts.items():
        assert f"cli-{name}".replace("_", "-") in page.ids, name
        if name in nodes:
            assert f"{name} --help starts it" in " ".join(text.split())
            continue
        want = _help_in_process(target, ["--help"], capsys).rstrip()
        assert want in [p.rstrip() for p in page.pre], f"{name} --help differs"
    campaign = _help_in_process("sdf_rotation_ros.entry:plot", ["--campaign", "DIR", "--help"],
                                capsys).rstrip()
    assert campaign in [p.rstrip() for p in page.pre]


# --- the pages -------------------------------------------------------------------------


def test_no_page_tells_a_user_to_read_shared(site: Path) -> None:
    """Users have no ../shared: no source page and no built page names it."""
    offenders = [str(p.relative_to(ROOT)) for p in DOCS.rglob("*")
                 if p.is_file() and p.suffix in (".md", ".py", ".rst", ".txt")
                 and "_build" not in p.parts and "../shared" in p.read_text("utf-8")]
    offenders += [str(p) for p in site.rglob("*.html") if "../shared" in p.read_text("utf-8")]
    assert not offenders, f"pages naming ../shared: {offenders}"


STUB = re.compile(r"\bStub\b|moves here|\bTODO\b|\bTBD\b")


def page_text(page: Path) -> str:
    """A page's prose: without its title, directives' fences and link targets."""
    lines = page.read_text(encoding="utf-8").split("\n")[1:]
    return "\n".join(line for line in lines if line.strip()
                     and not line.startswith(("```", ":", "(")))


def test_no_stub_page_remains() -> None:
    """Every page has content of its own: no "Stub ... moves here" placeholder, and prose
    beyond its title, or a directive that writes it (a toctree, a generated table)."""
    stubs = [str(p.relative_to(ROOT)) for p in docs_helpers.pages()
             if STUB.search(p.read_text(encoding="utf-8"))]
    assert not stubs, f"stub pages: {stubs}"
    thin = [str(p.relative_to(ROOT)) for p in docs_helpers.pages()
            if len(page_text(p)) < 200 and "```{" not in p.read_text(encoding="utf-8")]
    assert not thin, f"pages with next to nothing on them: {thin}"


def test_the_stub_check_finds_a_stub(tmp_path: Path) -> None:
    """The check itself: the round-1 placeholder and a title-only page are caught."""
    stub = tmp_path / "stub.md"
    stub.write_text("# Topics\n\nStub (round 2): the content of README.md § \"Topics\" "
                    "moves here.\n", encoding="utf-8")
    assert STUB.search(stub.read_text(encoding="utf-8"))
    bare = tmp_path / "bare.md"
    bare.write_text("# Topics\n\n```{toctree}\n```\n", encoding="utf-8")
    assert len(page_text(bare)) < 200


README = ROOT / "README.md"
README_MAX_LINES = 300


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation dropped (but
    ``-`` and ``_``), spaces to ``-``."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def test_the_readme_is_the_first_page_only() -> None:
    """README.md is at most 300 lines and keeps what must be on the first page: the two
    commands, the supported platforms, both install paths, where the ICDs and the
    documentation are, how to build the site and run the tests."""
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= README_MAX_LINES, len(text.splitlines())
    for fact in ("`scripts/run_sim.sh`", "`scripts/run_tests.sh`", "Debian 12",
                 "Python 3.10–3.13", "ROS 2 Jazzy", "PyPI wheels", "colcon build",
                 "rosdep install", "docs/reference/icd.md", "scripts/build_docs.sh",
                 "docs/_build/html", "docs/getting_started.md", "docs/index.md"):
        assert fact in text, f"README.md lost {fact!r}"
    assert re.search(r"!\[[^\]]+\]\(docs/[^)]+\.png\)", text), "README.md has no picture"
    assert "../shared" not in text


def test_every_relative_link_of_the_readme_resolves() -> None:
    """Each relative link of README.md names a file of the repository (so it works on
    GitHub) and, with a #fragment into a Markdown file, one of its headings."""
    text = README.read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    rel = [href for href in links if not urlsplit(href).scheme]
    assert len(rel) > 20 and any(h.startswith("docs/guide/") for h in rel)
    broken = []
    for href in rel:
        parts = urlsplit(href)
        target = ROOT / unquote(parts.path)
        if not target.is_file():
            broken.append(f"{href} (no such file)")
            continue
        if parts.fragment and target.suffix == ".md":
            headings = [github_slug(m) for m in re.findall(r"^#+ (.*)$",
                                                          target.read_text("utf-8"), re.M)]
            if parts.fragment not in headings:
                broken.append(f"{href} (no heading {parts.fragment!r})")
    assert not broken, "broken README links:\n" + "\n".join(broken)


def test_the_readmes_tour_commands_are_the_tested_ones() -> None:
    """The README's record-and-plot commands are the getting-started block that
    test_docs_commands.py runs, word for word (so the README's tour is exercised too)."""
    text = README.read_text(encoding="utf-8")
    blocks = [b.text for b in docs_helpers.command_blocks(text, "README.md")]
    tour = [b for b in blocks if "propagate" in b and "plot" in b]
    assert len(tour) == 1, blocks
    want = docs_command("cmd-tour-propagate-plot")
    assert " ".join(docs_helpers.commands(docs_helpers.CommandBlock("README.md", 0, None,
                                                                    tour[0])).split()) \
        == " ".join(want.split())


def test_every_command_block_is_run_by_a_test_or_marked_not_run() -> None:
    test_sources = "\n".join(p.read_text(encoding="utf-8")
                             for p in (ROOT / "test").glob("*.py"))
    blocks = docs_helpers.all_command_blocks()
    assert blocks, "the pages have no command block at all: is the scan broken?"
    found = docs_helpers.problems(blocks, test_sources)
    assert not found, "\n".join(found)


def test_the_command_block_check_finds_each_fault() -> None:
    """The check itself, on a page with one block of each kind."""
    page = """# P

```console
$ unmarked --run
```

```{code-block} console
:name: cmd-known

$ known
```

```{code-block} bash
:name: cmd-unknown

unknown
```

```sh
# not run: needs a second machine
remote
```

```sh
# not run:
no reason
```

```python
print("not a command block")
```
"""
    blocks = docs_helpers.command_blocks(page, "p.md")
    assert [b.name for b in blocks] == [None, "cmd-known", "cmd-unknown", None, None]
    found = docs_helpers.problems(blocks, 'docs_command("cmd-known")')
    assert len(found) == 3
    assert found[0].startswith("p.md:3: command block neither")
    assert "cmd-unknown is run by no test" in found[1]
    assert found[2].startswith("p.md:24:")  # "# not run:" with no reason
    assert docs_helpers.commands(blocks[1]) == "known\n"


# --- rosdoc2 ---------------------------------------------------------------------------


def test_rosdoc2_finds_the_docs() -> None:
    """package.xml exports rosdoc2.yaml, which names docs/ (rosdoc2 looks only in doc/ by
    itself) and turns its own sphinx-apidoc pages off (reference/api.md has the API)."""
    xml = (ROOT / "package.xml").read_text(encoding="utf-8")
    assert re.search(r"<export>.*<rosdoc2>rosdoc2.yaml</rosdoc2>.*</export>", xml, re.S)
    head, body = yaml.safe_load_all((ROOT / "rosdoc2.yaml").read_text(encoding="utf-8"))
    assert head == {"type": "rosdoc2 config", "version": 1}
    assert body["settings"]["never_run_sphinx_apidoc"] is True
    sphinx = next(b["sphinx"] for b in body["builders"] if "sphinx" in b)
    assert (ROOT / sphinx["user_doc_dir"] / "conf.py").is_file()


def test_conf_py_runs_from_rosdoc2s_wrapper(tmp_path: Path) -> None:
    """rosdoc2 copies docs/ into its build tree and exec()s conf.py from a wrapping
    conf.py there: conf.py finds its extensions and the package version all the same."""
    wrapped = tmp_path / "wrapped_sphinx_directory"
    shutil.copytree(DOCS, wrapped / "docs", ignore=shutil.ignore_patterns("_build"))
    (wrapped / "docs" / "conf.py").rename(wrapped / "docs" / "__conf.py")
    user_conf = wrapped / "docs" / "__conf.py"
    (wrapped / "conf.py").write_text(
        f"exec(open({str(user_conf)!r}).read())\n"
        "import importlib\n"
        "for ext in extensions:\n"
        "    importlib.import_module(ext)\n"
        "print('release', release, 'docs', DOCS_DIR)\n", encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", "import runpy; runpy.run_path('conf.py')"],
                          check=False, cwd=wrapped, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    xml = (ROOT / "package.xml").read_text(encoding="utf-8")
    version = re.search(r"<version>(.*)</version>", xml).group(1)
    assert proc.stdout.split() == ["release", version, "docs", str(wrapped / "docs")]


def test_the_plain_parameter_tables_are_what_the_code_gives() -> None:
    """docs/reference/parameters_plain.md (the tables readable on a code host, without
    building the site) is exactly the generator's output: it cannot drift either."""
    committed = (DOCS / params_reference.PLAIN_PAGE).read_text(encoding="utf-8")
    assert committed == params_reference.markdown(), (
        f"docs/{params_reference.PLAIN_PAGE} is stale: python docs/_ext/params_reference.py"
        f" > docs/{params_reference.PLAIN_PAGE}")
    for spec in all_specs():
        assert f"| `{spec.name}` |" in committed, spec.name
