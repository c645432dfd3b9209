"""Sphinx configuration of the sdf_rotation_ros documentation (MyST Markdown pages).

Built three ways, all from this file:

- ``scripts/build_docs.sh``: ``sphinx-build -W -n docs docs/_build/html`` in ``.venv``;
- the test suite (``test/test_docs.py``), the same build into a temporary directory;
- rosdoc2 (docs.ros.org): ``rosdoc2.yaml`` names ``docs/`` as the user documentation.
  rosdoc2 copies this directory into its own build tree and runs this file with ``exec``
  from a wrapping ``conf.py``, so ``__file__`` is then that wrapper's: the paths below are
  found, not assumed (:func:`_docs_dir`).

The reference pages are generated at build time from the code (``_ext/``): the parameter
tables from ``sdf_rotation_ros.config``, each console script's ``--help`` by running it.
"""

import sys
from pathlib import Path


def _docs_dir() -> Path:
    """This directory: beside ``__file__`` when Sphinx runs this file, ``docs/`` beside it
    when rosdoc2's wrapping ``conf.py`` runs it (rosdoc2 copies ``docs/`` there), else the
    working directory (Sphinx changes into the configuration directory)."""
    here = Path(globals().get("__file__", "conf.py")).resolve().parent
    for candidate in (here, here / "docs", Path.cwd(), Path.cwd() / "docs"):
        if (candidate / "_ext" / "params_reference.py").is_file():
            return candidate
    raise RuntimeError(f"cannot find the docs directory (its _ext/) from {here}")


DOCS_DIR = _docs_dir()
sys.path.insert(0, str(DOCS_DIR / "_ext"))
# The package documented: the source tree's (this checkout) when there is one, so a build
# from a work tree documents that tree and not another editable install.
_ROOT = DOCS_DIR.parent
if (_ROOT / "sdf_rotation_ros" / "__init__.py").is_file():
    sys.path.insert(0, str(_ROOT))  # (console_help gives it to its subprocesses too)

project = "sdf_rotation_ros"
author = "sdf_rotation_ros developers"
copyright = "sdf_rotation_ros developers, Apache-2.0"


def _package_version() -> str:
    """package.xml's <version> (the one version of the package)."""
    import re

    xml = _ROOT / "package.xml"
    if xml.is_file():
        found = re.search(r"<version>\s*([^<\s]+)\s*</version>", xml.read_text("utf-8"))
        if found:
            return found.group(1)
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("sdf_rotation_ros")
    except PackageNotFoundError:
        return "unknown"


release = version = _package_version()

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx_rtd_theme",
    "params_reference",  # _ext/: the parameter reference, from config.PARAMETERS
    "console_help",  # _ext/: each console script's --help, run at build time
]

root_doc = "index"
# The pages are Markdown; reST too, for rosdoc2's own index.rst, which includes docs/index
# when rosdoc2 builds the site inside its own tree.
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
# reference/parameters_plain.md: the same tables as plain Markdown, for a code host
exclude_patterns = ["_build", "_ext", "**/_build", "**/_ext", "Thumbs.db", ".DS_Store",
                    "reference/parameters_plain.md"]

# No typographic quotes and dashes: option names (--help) and quoted values must read as
# they are typed.
smartquotes = False

# MyST: Markdown with the directives and roles of Sphinx.
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3  # [text](page.md#a-section-title) links to headings

# Every cross-reference must resolve (-n, and -W in the build): a broken internal link or
# a Python name autodoc cannot find fails the build. The exceptions are names from other
# projects, which the offline build has no inventory for (no intersphinx: the build must
# not need the network); each entry says why it is here.
nitpicky = True
nitpick_ignore_regex = [
    # numpy's array types in signatures (numpy.typing.NDArray, numpy.float64, ...)
    (r"py:.*", r"(numpy|np|numpy\.typing|npt)\..*"),
    (r"py:.*", r"(NDArray|ArrayLike|np\.ndarray|ndarray)"),
    # rclpy and the ROS message types the harness takes and returns
    (r"py:.*", r"(rclpy|geometry_msgs|sensor_msgs|std_srvs|rosgraph_msgs|builtin_interfaces|"
     r"simulation_interfaces|diagnostic_msgs|rcl_interfaces|tf2_msgs)(\..*)?"),
    (r"py:.*", r"(Node|Time|Duration|Publisher|Subscription|Client|Future)"),
    # the standard library's, for the same reason (no inventory offline)
    (r"py:.*", r"(collections\.abc|typing|types|pathlib|dataclasses|enum|threading)\..*"),
    (r"py:.*", r"(Sequence|Mapping|Iterable|Iterator|Callable|Any|Path)"),
    # The package's docstrings name a class's members by their bare name (:meth:`step`),
    # from the module docstring too, where Sphinx cannot tell which class is meant; they
    # are pointers within the text, not links to another page. A dotted name still has
    # to resolve.
    (r"py:(meth|attr|data|func|obj)", r"[A-Za-z_]\w*"),
    # the node's spin loop, which the harness's docstring points to: internal, not on the
    # API page
    (r"py:func", r"sdf_rotation_ros\.ros\.spinning\.run"),
]

autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "description"
autodoc_class_signature = "separated"
# rclpy and the message packages are installed wherever the package runs (the PyPI ROS
# wheels of requirements.txt, or a ROS install), so nothing is mocked here. rosdoc2 mocks
# whatever of package.xml's exec_depends it cannot import.

html_theme = "sphinx_rtd_theme"  # rosdoc2's theme (it overrides html_theme with it)
html_theme_options = {"navigation_depth": 3, "collapse_navigation": False}
html_title = "sdf_rotation_ros"
html_static_path = [str(DOCS_DIR / "_static")]  # absolute: rosdoc2 runs us from elsewhere
html_css_files = ["sdf_docs.css"]

# rosdoc2: keep our two extensions (it drops extensions it does not know unless allowed),
# and do not add its own sphinx-apidoc pages beside reference/api.md (rosdoc2.yaml).
rosdoc2_settings = {"allow_other_extensions": True}

# console_help: invocations beside `NAME --help` (plot on a campaign's output directory
# parses other options)
sdf_console_help_variants = {"plot": [["--campaign", "DIR", "--help"]]}
