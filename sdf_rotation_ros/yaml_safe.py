"""The one way the package reads a YAML file: PyYAML's safe loader with its aliases bounded.

An alias bomb ("billion laughs": ten aliases of ten aliases of …) is a few hundred bytes of
text whose document, once its aliases are expanded, has 10⁹ nodes. PyYAML composes and
constructs it quickly (the aliases share their objects), but whatever walks the result
(``flatten``, a comparison, ``repr``) then runs for hours. :class:`BoundedComposer` counts
every document's nodes **as expanded** while it composes them (an alias counts as the
whole subtree it names) and refuses a document beyond :data:`MAX_NODES` at the alias that
crosses the bound, in time linear in the text. A params file may hold no alias at all, as
rcl's parser refuses every alias ("Will not support aliasing"): ``aliases=False``.

No ROS import; nothing in the package above imports a command-line tool from here.
"""

from __future__ import annotations

from typing import IO, Any

import yaml
from yaml import composer, events, nodes

# Expanded nodes (scalars, lists, mappings) of one document: a campaign or params file has
# a few hundred; the largest test schedule item a few dozen.
MAX_NODES = 100_000


class YamlBombError(yaml.YAMLError):
    """A document whose aliases expand beyond :data:`MAX_NODES`, a recursive alias, or an
    alias where none is allowed; the message is one line of bounded size."""


class BoundedComposer(composer.Composer):
    """PyYAML's composer, giving each node its size as its aliases expand it (an attribute
    of the node, so nothing is kept beside the tree) and refusing a node beyond
    :attr:`max_nodes`: the document's root is the largest."""

    max_nodes: int = MAX_NODES
    allow_aliases: bool = True

    def compose_node(self, parent: Any, index: Any) -> Any:
        alias = self.check_event(events.AliasEvent)
        line = 0
        if alias:
            event = self.peek_event()
            line = event.start_mark.line + 1 if event.start_mark else 0
            if not self.allow_aliases:
                raise YamlBombError(
                    f"line {line}: an alias (*{str(event.anchor)[:32]}) is not allowed here "
                    "(rcl's parameter parser refuses every alias)")
        node = super().compose_node(parent, index)
        size = getattr(node, _SIZE, None)
        if alias:
            if size is None:
                raise YamlBombError(f"line {line}: a recursive alias (an alias inside the "
                                    "node it names)")
            return node
        size = 1
        if isinstance(node, nodes.SequenceNode):
            size += sum(getattr(c, _SIZE, 1) for c in node.value)
        elif isinstance(node, nodes.MappingNode):
            size += sum(getattr(k, _SIZE, 1) + getattr(v, _SIZE, 1) for k, v in node.value)
        if size > self.max_nodes:
            mark = node.start_mark
            raise YamlBombError(
                f"line {mark.line + 1 if mark else 0}: the document expands to more than "
                f"{self.max_nodes} nodes through its aliases (an alias bomb?)")
        setattr(node, _SIZE, size)
        return node


_SIZE = "_sdf_expanded_size"


class SafeLoader(yaml.SafeLoader, BoundedComposer):
    """``yaml.SafeLoader`` with :class:`BoundedComposer`'s bound (aliases allowed)."""


class NoAliasLoader(SafeLoader):
    """:class:`SafeLoader` refusing every alias, as rcl's parameter parser does."""

    allow_aliases = False


def safe_load(stream: str | bytes | IO[Any], loader: type[SafeLoader] = SafeLoader) -> Any:
    """The single document of ``stream``, as ``yaml.safe_load`` reads it, bounded as the
    module docstring says (:class:`YamlBombError`, a ``yaml.YAMLError``, beyond)."""
    return yaml.load(stream, Loader=loader)
