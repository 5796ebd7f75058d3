"""Sphinx extension: write the scenario reference and the controller pages from wmrctl itself.

The pages are generated at every build (``builder-inited``) from the scenario schema
(:data:`wmrctl.controllers.scenarios.SECTIONS`, the ``key(...)`` metadata: unit, description,
checks, choices) and from the controller registry, so they cannot drift from the code. They are
committed too (``docs/generated/``), so that the manual's links resolve on GitHub;
``tests/test_links.py`` checks that the committed pages are current, and
``python docs/_ext/wmrctl_reference.py`` rewrites them. A controller registered by a plug-in
before the build (``WMRCTL_DOCS_PLUGINS``, a path list) gets its section and its page too (a
local build then changes the committed pages). :func:`missing_documentation` is the check
``tests/test_docs.py`` runs: a key without a description, or a real-valued key without a unit
that is not declared dimensionless.
"""

from __future__ import annotations

import dataclasses
import os
import re
import typing
from pathlib import Path
from typing import Any

#: Real-valued keys that are dimensionless by nature (a ratio, a weight, a friction coefficient,
#: a normalised width): ``(section, key)``. Any other real-valued key must give a unit, so that a
#: new gain cannot enter the reference without one.
DIMENSIONLESS = {
    ("plant", "uncertainty"),
    ("fuzzy", "gamma"),
    ("fuzzy", "sigma"),
    ("fuzzy", "integral_limit"),
    ("fuzzy_no_ff", "sigma"),
    ("fuzzy_no_ff", "integral_limit"),
    ("backstepping_eq9", "gamma"),
    ("linear", "zeta"),
    ("integral_backstepping", "zeta_x"),
    ("metrics", "steady_fraction"),
    ("mujoco", "floor_friction"),
    ("montecarlo", "uncertainty"),
}

GENERATED = "generated"


def _is_real(hint: Any) -> bool:
    """True for float, a tuple of floats or an optional one (a key that needs a unit)."""
    if hint is float:
        return True
    args = [a for a in typing.get_args(hint) if a is not type(None) and a is not Ellipsis]
    return bool(args) and all(_is_real(a) for a in args)


def _type_text(hint: Any) -> str:
    if typing.get_origin(hint) is typing.Literal:
        return "string"
    if hint in (float, int, bool, str):
        return {float: "float", int: "integer", bool: "boolean", str: "string"}[hint]
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if type(None) in typing.get_args(hint):
        return f"{_type_text(args[0])} or omitted"
    if args and args[-1] is Ellipsis:
        return f"array of {_type_text(args[0])}"
    if args:
        inner = {_type_text(a) for a in args}
        return f"array of {len(args)} {inner.pop()}" if len(inner) == 1 else "array"
    return getattr(hint, "__name__", str(hint))


def sections() -> list[tuple[str, str, type]]:
    """Every (section, kind, dataclass) of a scenario file, in file order (kind "" if none)."""
    from wmrctl.controllers.scenarios import SECTIONS

    out = []
    for name, spec in SECTIONS.items():
        if spec.kinds:
            out.extend((name, kind, cls) for kind, cls in spec.kinds.items())
        else:
            out.append((name, "", spec.cls))
    return out


def rows(cls: type) -> list[dict[str, str]]:
    """One row per key of a section class: key, type, unit, default, bounds, description."""
    from wmrctl.scenario.schema import _choices, _hints, _toml_value

    hints = _hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        meta = f.metadata
        bounds = [c.text for c in meta.get("checks", ())]
        choices = _choices(meta)
        if choices:
            bounds.append(" | ".join(choices))
        default = f.default
        out.append(
            {
                "key": f.name,
                "type": _type_text(hints[f.name]),
                "unit": meta.get("unit", ""),
                "default": "omitted" if default is None else _toml_value(default),
                "bounds": ", ".join(bounds),
                "doc": meta.get("doc", ""),
                "real": _is_real(hints[f.name]),
            }
        )
    return out


def section_problems(name: str, kind: str, cls: type) -> list[str]:
    """What the reference cannot document in one section class: ``"[section] key: problem"``."""
    problems = []
    for row in rows(cls):
        where = f"[{name}]{f' ({kind})' if kind else ''} {row['key']}"
        if not row["doc"]:
            problems.append(f"{where}: no description")
        if row["real"] and not row["unit"] and (name, row["key"]) not in DIMENSIONLESS:
            problems.append(f"{where}: no unit (declare it dimensionless in the docs)")
    return problems


def missing_documentation() -> list[str]:
    """Keys of every section (each registered controller's included) the reference cannot
    document: a key without a description, or a real-valued key without a unit that is not
    declared :data:`DIMENSIONLESS`."""
    return [p for name, kind, cls in sections() for p in section_problems(name, kind, cls)]


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def scenario_reference() -> str:
    """The scenario reference page (MyST Markdown)."""
    from wmrctl.registry import controllers

    by_section = {c.section: c for c in controllers()}
    lines = [
        "# Scenario reference",
        "",
        "Every section and key of a scenario file, generated from the schema at each build "
        "(`docs/_ext/wmrctl_reference.py`). Units: metres, radians, seconds; `–` for a "
        "dimensionless number. Every key is optional: an omitted key takes the default shown. "
        "A value outside its bounds, an unknown section or key, or a wrong type is one error "
        "line naming the file, section and key (exit code 2).",
        "",
    ]
    last = None
    for name, kind, cls in sections():
        if name != last:
            lines += [f"## `[{name}]`", ""]
            ctrl = by_section.get(name)
            if ctrl is not None:
                lines += [
                    f"Gains of the controller `{ctrl.name}` ({ctrl.label}); block parameters "
                    f"`{ctrl.prefix}_<key>`. See [the controllers](../controllers.md).",
                    "",
                ]
            last = name
        doc = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        if kind:
            lines += [f'### `kind = "{kind}"`', ""]
        lines += [doc, ""]
        lines += ["| key | type | unit | default | bounds | description |", "|---" * 6 + "|"]
        for row in rows(cls):
            unit = row["unit"] or ("–" if row["real"] else "")
            cells = [f"`{row['key']}`", row["type"], unit, f"`{row['default']}`", row["bounds"]]
            cells.append(row["doc"])
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _names(tunables):
    return ", ".join(f"``{t.name}``" for t in tunables)


def controller_pages() -> str:
    """The generated part of the controllers page (reStructuredText, included by it)."""
    from wmrctl.registry import controllers

    lines = []
    for ctrl in controllers():
        title = f"``{ctrl.name}``: {ctrl.label}"
        lines += [title, "-" * len(title), ""]
        lines += [f"*Reference:* {ctrl.presentation.citation}", ""]
        lines += [
            f"*Scenario section:* ``[{ctrl.section}]``; block parameters ``{ctrl.prefix}_<key>``;",
            f"state: {', '.join(f'``{s}``' for s in ctrl.states) or 'none'};",
            f"tuned by ``wmrctl tune``: {_names(t for t in ctrl.tunables if t.by_default)};",
            *(
                [f"also tunable when named: {_names(extra)};"]
                if (extra := [t for t in ctrl.tunables if not t.by_default])
                else []
            ),
            "analytic linearisation: "
            f"{'yes' if ctrl.analysis.linearization else 'no (numerical)'}.",
            "",
        ]
        module = ctrl.law.__module__
        if module.startswith("wmrctl."):
            lines += [f".. automodule:: {module}", "   :no-members:", "   :no-index:", ""]
        rows_ = rows(ctrl.config)
        lines += [".. list-table:: Gains", "   :header-rows: 1", ""]
        lines += ["   * - key", "     - unit", "     - default", "     - description"]
        for row in rows_:
            unit = row["unit"] or ("–" if row["real"] else "")
            lines += [f"   * - ``{row['key']}``", f"     - {unit}"]
            lines += [f"     - ``{row['default']}``", f"     - {escape_bars(row['doc'])}"]
        lines.append("")
    return "\n".join(lines)


def write_pages(srcdir: str | Path) -> list[Path]:
    """Write the generated pages under ``srcdir/generated``; return their paths."""
    import wmrctl

    for plugin in filter(None, os.environ.get("WMRCTL_DOCS_PLUGINS", "").split(os.pathsep)):
        wmrctl.load_plugin(plugin)
    out = Path(srcdir) / GENERATED
    out.mkdir(exist_ok=True)
    pages = {"scenario-reference.md": scenario_reference(), "controllers.rst": controller_pages()}
    paths = []
    for name, text in pages.items():
        path = out / name
        # Rewrite only on change, so that Sphinx's incremental build stays incremental.
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def _on_builder_inited(app: Any) -> None:
    write_pages(app.srcdir)


_LITERAL = re.compile(r"(``.*?``)")


def escape_bars(line: str) -> str:
    """Escape ``|x|`` (an absolute value in plain-text docstrings) so reST does not read a
    substitution; leave literals and table rows alone."""
    stripped = line.strip()
    table_row = stripped.startswith("+-") or (stripped.startswith("|") and stripped.endswith("|"))
    if table_row or "|" not in line:
        return line
    parts = _LITERAL.split(line)
    return "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)


def _on_docstring(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    # The docstrings are written to be read in a terminal too, where |e_y| is plain text.
    lines[:] = [escape_bars(line) for line in lines]


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _on_builder_inited)
    # Priority below numpydoc's (500): escape before numpydoc turns sections into reST tables.
    app.connect("autodoc-process-docstring", _on_docstring, priority=400)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


if __name__ == "__main__":
    # Rewrite the committed pages (the built-in controllers only, as tests/test_links.py checks).
    for page in write_pages(Path(__file__).resolve().parents[1]):
        print(f"wrote {page}")
