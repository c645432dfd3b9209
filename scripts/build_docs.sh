#!/usr/bin/env bash
# Build the documentation site (docs/, Sphinx + MyST) into docs/_build/html, installing
# what it needs into .venv first (scripts/setup_env.sh dev: Sphinx, myst-parser and the
# theme are in requirements-dev.txt). Warnings are errors and every cross-reference must
# resolve (-W -n), as in the test suite (test/test_docs.py).
#
# Usage: scripts/build_docs.sh [sphinx-build options...]
#   SDF_DOCS_SKIP_SETUP=1  use .venv as it is (the test suite; a shared .venv)
#   SDF_DOCS_OUT=DIR       write the site into DIR instead of docs/_build/html
#   SDF_DOCS_SRC=DIR       build the pages and conf.py of DIR instead of docs/ (the tests)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${SDF_DOCS_SKIP_SETUP:-}" ]; then
  scripts/setup_env.sh dev
fi
out=${SDF_DOCS_OUT:-docs/_build/html}
# The doctrees beside the site, not in it (they are not published), and not in the work
# tree when the site goes elsewhere; -E: read every page again (the generated pages come
# from the code, which Sphinx does not watch).
exec .venv/bin/python -m sphinx -b html -W --keep-going -n -E -q \
  -d "$out.doctrees" "${SDF_DOCS_SRC:-docs}" "$out" "$@"
