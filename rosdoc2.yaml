## rosdoc2 (docs.ros.org): how it builds this package's documentation. package.xml's
## <export> points here. The site is docs/ (Sphinx + MyST, docs/conf.py), which rosdoc2
## does not look for by itself (it looks in doc/).
type: 'rosdoc2 config'
version: 1

---

settings: {
    ## docs/reference/api.md documents the Python API (autodoc); rosdoc2's own
    ## sphinx-apidoc pages of every module would document it a second time.
    never_run_sphinx_apidoc: true,
    ## A Python package: no C++ API.
    never_run_doxygen: true,
}
builders:
    - sphinx: {
        name: 'sdf_rotation_ros',
        user_doc_dir: 'docs',
      }
