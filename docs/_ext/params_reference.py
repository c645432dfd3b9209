"""Sphinx extension: the parameter reference, generated from ``sdf_rotation_ros.config``.

``{sdf-parameters}`` writes the table of :data:`~sdf_rotation_ros.config.PARAMETERS` (one
table per group: the node's own, then ``orbit.*``, ``ccsds_udp.*``, ``uart.*``);
``{sdf-parameters}`` with ``:device: wheel`` (``point``, ``imu``, ``star_tracker``, ``uart``)
the parameters a device listed in its names parameter gets, from the spec function of
:data:`~sdf_rotation_ros.config.NAMED_DEVICES`, with ``<name>`` for the device's name
(``:device: fault``: ``faults.<name>.*`` of every fault device, ``config.fault_specs``). The
pages hold no parameter text of their own, so they cannot drift from the node.

Each row is a link target ``param-NAME`` (``{ref}`param-physics_rate```,
``{ref}`param-imus.<name>.rate```).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

PLACEHOLDER = "<name>"
COLUMNS = ("Name", "Type", "Default", "Unit", "Range / constraints", "Set at run time",
           "Meaning")
WIDTHS = (16, 8, 12, 7, 18, 6, 33)


def device_kinds() -> dict[str, tuple[str, Any]]:
    """Device kind (``wheel``, ...) → (its names parameter, its spec function)."""
    from sdf_rotation_ros import config

    kinds = {"application_point_names": "point", "wheel_names": "wheel",
             "imu_names": "imu", "star_tracker_names": "star_tracker",
             "magnetometer_names": "magnetometer", "magnetorquer_names": "magnetorquer",
             "sun_sensor_names": "sun_sensor", "uart_devices": "uart"}
    out = {kinds[list_name]: (list_name, specs) for list_name, specs in config.NAMED_DEVICES}
    # every fault device (faults.device_order): IMU channels, sensors, wheels, ..., links
    out["fault"] = ("faults.device_order", config.fault_specs)
    return out


def ros_type(default: Any, list_type: str = "") -> str:
    """The ROS parameter type the node declares for a parameter with this default and
    ``ParamSpec.list_type`` (as ``attitude_sim._descriptor`` does; test_docs.py checks the
    two agree)."""
    if isinstance(default, list):
        if not default:
            return "double[]" if list_type == "double" else "string[]"
        return "string[]" if isinstance(default[0], str) else "double[]"
    if default is None:  # a required vector (a wheel's axis, a point's position)
        return "double[]"
    return {bool: "bool", int: "integer", float: "double", str: "string"}[type(default)]


def shown_default(default: Any) -> str:
    """``default`` as it is written in a parameter file (YAML)."""
    if default is None:
        return "required"
    if isinstance(default, bool):
        return "true" if default else "false"
    if isinstance(default, str):
        return f'"{default}"'
    if isinstance(default, float):
        return repr(default) if math.isfinite(default) else str(default)
    if isinstance(default, list):
        return "[" + ", ".join(shown_default(v) for v in default) + "]"
    return str(default)


def shown_range(spec: Any) -> str:
    """The closed range and the other constraints of ``spec``, in one cell."""
    parts = []
    rng = getattr(spec, "range", None)
    if rng is not None:
        parts.append(f"[{rng[0]:g}, {rng[1]:g}]")
    if getattr(spec, "constraints", ""):
        parts.append(spec.constraints)
    return "; ".join(parts)


def group_of(name: str) -> str:
    """The table a parameter of PARAMETERS goes in: its dotted prefix, or the node's."""
    return name.split(".", 1)[0] if "." in name else ""


def rows_of(specs: list[Any], derived: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """One row of cell texts per parameter spec, in the table's order."""
    rows = []
    for spec in specs:
        default = shown_default(spec.default)
        if spec.name in derived:
            default += " (follows physics_rate)"
        rows.append((spec.name, ros_type(spec.default, spec.list_type), default, spec.unit or "",
                     shown_range(spec), "no" if spec.read_only else "yes", spec.description))
    return rows


def label(name: str) -> str:
    """The label of parameter ``name``, for ``{ref}``: ``param-imus.<name>.rate``."""
    return "param-" + name.lower()


def target_id(name: str) -> str:
    """The HTML id of parameter ``name``'s row (``param-imus-name-rate``)."""
    return nodes.make_id(label(name).replace("<", "").replace(">", ""))


class ParametersDirective(SphinxDirective):
    """``{sdf-parameters} [GROUP]`` or ``:device: KIND``: a generated parameter table."""

    optional_arguments = 1
    option_spec: ClassVar[dict[str, Any]] = {"device": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        from sdf_rotation_ros import config

        self.env.note_dependency(config.__file__)
        self.env.sdf_generated_docs = getattr(self.env, "sdf_generated_docs", set())
        self.env.sdf_generated_docs.add(self.env.docname)
        what = self.arguments[0] if self.arguments else ""
        kinds = device_kinds()
        device = self.options.get("device")
        if device is not None:
            if device not in kinds:
                raise self.error(f"sdf-parameters: no device kind {device!r} (kinds: "
                                 f"{sorted(kinds)})")
            specs = list(kinds[device][1](PLACEHOLDER))
        else:
            specs = [p for p in config.PARAMETERS if group_of(p.name) == what]
            if not specs:
                raise self.error(f"sdf-parameters: no parameter group {what!r} (groups: "
                                 f"{sorted({group_of(p.name) for p in config.PARAMETERS})}, "
                                 f"devices: {sorted(kinds)})")
        return [self.table(rows_of(specs, getattr(config, "DERIVED_DEFAULTS", ())))]

    def table(self, rows: list[tuple[str, ...]]) -> nodes.table:
        table = nodes.table(classes=["sdf-parameters"])
        group = nodes.tgroup(cols=len(COLUMNS))
        table += group
        for width in WIDTHS:
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        group += head
        head += self.row([nodes.paragraph(text=c) for c in COLUMNS])
        body = nodes.tbody()
        group += body
        std = self.env.get_domain("std")
        for cells in rows:
            name = cells[0]
            tid = target_id(name)
            first = nodes.paragraph()
            first += nodes.literal(text=name)
            entry_nodes = [first] + [nodes.paragraph(text=c) for c in cells[1:]]
            entry_nodes[1] = nodes.paragraph("", "", nodes.literal(text=cells[1]))
            entry_nodes[2] = nodes.paragraph("", "", nodes.literal(text=cells[2]))
            row = self.row(entry_nodes)
            row["ids"].append(tid)
            self.state.document.note_explicit_target(row)
            std.note_hyperlink_target(label(name), self.env.docname, tid, name)
            body += row
        return table

    @staticmethod
    def row(cells: list[nodes.Node]) -> nodes.row:
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            entry += cell
            row += entry
        return row


def always_reread(app: Sphinx, env: Any, added: set[str], changed: set[str],
                  removed: set[str]) -> list[str]:
    """The generated pages are read again on every build: the code they come from is not a
    source file Sphinx watches."""
    return sorted(getattr(env, "sdf_generated_docs", set()) - removed)


def purge(app: Sphinx, env: Any, docname: str) -> None:
    getattr(env, "sdf_generated_docs", set()).discard(docname)


def merge(app: Sphinx, env: Any, docnames: set[str], other: Any) -> None:
    env.sdf_generated_docs = getattr(env, "sdf_generated_docs", set()) | (
        getattr(other, "sdf_generated_docs", set()) & set(docnames))


PLAIN_PAGE = "reference/parameters_plain.md"  # committed; test_docs.py keeps it equal


def markdown() -> str:
    """Every table of the reference as plain Markdown (what :data:`PLAIN_PAGE` holds, for
    reading on a code host without building the site)."""
    from sdf_rotation_ros import config

    derived = getattr(config, "DERIVED_DEFAULTS", ())

    def table(specs: list[Any]) -> list[str]:
        out = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        for cells in rows_of(specs, derived):
            shown = [f"`{c}`" if i < 3 else c.replace("<", "&lt;").replace(">", "&gt;")
                     for i, c in enumerate(cells)]
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in shown) + " |")
        return out

    lines = ["# Parameters (plain tables)", "",
             "Generated from `PARAMETERS` and the device spec functions in "
             "`sdf_rotation_ros/config.py` by `docs/_ext/params_reference.py` (`python "
             "docs/_ext/params_reference.py > docs/" + PLAIN_PAGE + "`); the test suite "
             "fails when this file differs from what the code gives. The documentation "
             "site's [parameter reference](parameters.md) is the same tables, with links.", ""]
    groups = ["", *sorted({group_of(p.name) for p in config.PARAMETERS} - {""})]
    for group in groups:
        lines += [f"## {'The node' if not group else f'`{group}.*`'}", ""]
        lines += [*table([p for p in config.PARAMETERS if group_of(p.name) == group]), ""]
    titles = {"point": "An application point", "wheel": "A reaction wheel", "imu": "An IMU",
              "star_tracker": "A star tracker", "magnetometer": "A magnetometer",
              "magnetorquer": "A magnetorquer", "sun_sensor": "A sun sensor",
              "uart": "A device UART"}
    for kind, (list_name, specs) in device_kinds().items():
        if kind == "fault":
            lines += ["## A fault device (each name of `faults.device_order`: `<imu>.gyro`, "
                      "`<imu>.accel`, each sensor, wheel, magnetorquer, application point, "
                      "`ccsds_udp`, `uart.<device>`)", ""]
            lines += [*table(list(specs(PLACEHOLDER))), ""]
            continue
        lines += [f"## {titles.get(kind, kind)} (each name in `{list_name}`)", ""]
        lines += [*table(list(specs(PLACEHOLDER))), ""]
    return "\n".join(lines)


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("sdf-parameters", ParametersDirective)
    app.connect("env-get-outdated", always_reread)
    app.connect("env-purge-doc", purge)
    app.connect("env-merge-info", merge)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True,
            "env_version": 1}


if __name__ == "__main__":
    print(markdown(), end="")
