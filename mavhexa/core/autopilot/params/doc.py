"""The parameter table of docs/mavlink.md, generated: ``mavhexa --param-table``."""

from __future__ import annotations

from mavhexa.core.autopilot.params.table import ParamRegistry
from mavhexa.core.autopilot.params.tree import Tree


def markdown_table(registry: ParamRegistry | None = None) -> str:
    """The parameter table of docs/mavlink.md (``mavhexa --param-table``)."""
    reg = registry or ParamRegistry()
    tree = Tree()
    rows = ["| name | default | range | field | meaning |", "| --- | --- | --- | --- | --- |"]
    for p in reg.defs:
        where = ".".join(p.path[1:]) + (f"[{p.item}]" if p.item is not None else "")
        scale = f" x {p.scale:g}" if p.scale != 1.0 else ""
        doc = p.doc + ("; applied at the next reboot" if p.reboot else "")
        rows.append(f"| `{p.name}` | {reg.get(tree, p.name):.6g} | {p.allowed()} | "
                    f"`{p.path[0]}.{where}`{scale} | {doc} |")
    return "\n".join(rows) + "\n"

