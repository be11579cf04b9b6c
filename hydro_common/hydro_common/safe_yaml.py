"""
Reading YAML files that may be hostile.

A size cap, a bound on alias expansion, and numbers as YAML 1.2 writes them.

Every file the suite reads as YAML (scenarios, parameter and arm sets, node parameter
files, a bag's metadata.yaml) goes through `load_yaml`:

- a file over `MAX_FILE_BYTES` (1 MiB) is refused before it is parsed;
- a document whose aliases expand it beyond `MAX_EXPANDED` (4 Mi units: one per node
  plus one per character of scalar text, counted as if every alias were written out) is
  refused before anything is built from it (a "billion laughs" costs nothing to parse, but
  whatever walks or prints it afterwards pays for every copy); a recursive alias too;
- ``1.05e5`` and ``1e9`` are numbers (YAML 1.1, PyYAML's default, reads them as strings),
  so a string is only ever what the file quoted: ``duration: "0.2"`` stays a string and is
  refused by the loaders as a wrong type.

A file within the size cap and without aliases is always within the expansion bound.
"""
from __future__ import annotations

import re
from pathlib import Path

import yaml

from .errors import ParameterError

MAX_FILE_BYTES = 1 << 20          # 1 MiB
MAX_EXPANDED = 4 << 20            # nodes + characters of scalar text, aliases expanded

_BASE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class YamlLimitError(ParameterError):
    """A YAML file refused for its size or for what its aliases expand to."""


class Loader(_BASE):  # type: ignore[misc, valid-type]
    """yaml's safe loader (libyaml's when installed) with YAML 1.2 exponent floats."""


# YAML 1.2 floats that YAML 1.1's resolver leaves as strings: an exponent without a sign or
# without a decimal point (1e9, 1.05e5, 2E+3); the others resolve as before
Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _expanded_size(root: yaml.Node, where: str, limit: int) -> int:
    """
    Return the size of the document under `root` with every alias written out.

    Memoised on the node graph, so a billion laughs costs as many steps as it has distinct nodes.
    """
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            children = []
        if children_done:
            open_nodes.discard(key)
            scalar = isinstance(node, yaml.ScalarNode)
            size = 1 + (len(node.value) if scalar else sum(sizes[id(c)] for c in children))
            if size > limit:
                raise YamlLimitError(f"{where}: its aliases expand it beyond {limit:,} nodes and "
                                     f"characters (a YAML bomb?); refused")
            sizes[key] = size
            continue
        if key in sizes:
            continue
        if key in open_nodes:
            raise YamlLimitError(f"{where}: holds a recursive alias (a node that contains "
                                 f"itself); refused")
        open_nodes.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(root)]


def loads(text: str | bytes, where: str = "YAML text", limit: int = MAX_EXPANDED) -> object:
    """
    Parse one YAML document with `Loader`, refusing one that expands beyond `limit`.

    Raises yaml.YAMLError for invalid YAML and YamlLimitError past the bound.
    """
    loader = Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, where, limit)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_yaml(path: str | Path, what: str, max_bytes: int = MAX_FILE_BYTES) -> object:
    """
    Return the document of the YAML file `path` (`what` names it in messages: "scenario file").

    Raises OSError when it cannot be read, yaml.YAMLError when it is not YAML, and
    YamlLimitError (a ParameterError: one line, exit 2) when it is larger than `max_bytes`
    or its aliases expand beyond `MAX_EXPANDED`.
    """
    with open(path, "rb") as fh:
        data = fh.read(max_bytes + 1)       # at most this much, whatever the file claims to be
    if len(data) > max_bytes:
        raise YamlLimitError(f"{what} {path} is larger than {max_bytes // 1024} KiB; YAML files "
                             f"are limited to that size")
    return loads(data, f"{what} {path}")
