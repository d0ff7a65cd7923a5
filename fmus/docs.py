"""The FMUs' port and parameter tables as Markdown, generated from the port tables (for docs/fmus.md)."""

from __future__ import annotations

from fmus.physics import ports

BEGIN = "<!-- BEGIN GENERATED PORT TABLES (drilltwin fmus ports) -->"
END = "<!-- END GENERATED PORT TABLES -->"


def _rows_for_segments(comp):
    """Collapse the per-segment outputs segment[1..60].* into one row each."""
    seen = set()
    for p in comp.ports:
        if p.name.startswith("segment["):
            field = p.name.split(".")[-1]
            if field in seen:
                continue
            seen.add(field)
            yield p.causality, f"segment[j].{field}", p.unit, p.description.replace("segment 1's", "segment j's") + " (j = 1..60)"
        else:
            yield p.causality, p.name, p.unit, p.description + ("; optional, a vendor component may omit it" if p.optional else "")


def ports_markdown() -> str:
    out = [BEGIN]
    for comp in ports.COMPONENTS:
        out += ["", f"#### {comp.model_identifier}.fmu (instance `{comp.instance}`)", "", comp.description + ".", "",
                "| causality | name | unit | description |", "|---|---|---|---|"]
        for causality, name, unit, text in _rows_for_segments(comp):
            out.append(f"| {causality} | `{name}` | {unit} | {text} |")
        out += ["", "| parameter | default | unit | description |", "|---|---|---|---|"]
        for p in comp.parameters:
            out.append(f"| `{p.name}` | {p.default:g} | {p.unit} | {p.description} |")
    out += ["", "Connections of the built-in system (all identities):", ""]
    out += [f"- `{a}.{av}` -> `{b}.{bv}`" for a, av, b, bv in ports.CONNECTIONS]
    out.append(END)
    return "\n".join(out)
