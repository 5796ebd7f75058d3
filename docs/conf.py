"""Sphinx configuration of the wmrctl manual (``sphinx-build -W --keep-going -b html docs OUT``)."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import wmrctl  # noqa: E402  (the extension and autodoc import it anyway; fail early if missing)

project = "wmrctl"
author = "wmrctl developers"
copyright = "wmrctl developers"
release = getattr(wmrctl, "__version__", "")

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "myst_parser",
    "wmrctl_reference",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
# generated/controllers.rst is included by controllers.md, not a page of its own.
exclude_patterns = ["_build", "**.ipynb_checkpoints", "generated/controllers.rst"]
root_doc = "index"
# Every cross-reference must resolve (a renamed function is a build error, not a dead link).
nitpicky = True

autosummary_generate = True
autodoc_default_options = {"members": True}
# numpydoc: no per-class member tables (autosummary lists the members), and no cross-reference
# lookups for the free-text type descriptions ("array of shape (N, 3)").
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
# The docstring checks (numpydoc's codes, the same set tests/test_docstrings.py applies to every
# public function and class of the package): a docstring exists (GL08), its summary is a line
# of its own, capitalised and ending in a period (SS01-SS04), its sections are known and in order
# (GL03, GL05-GL07, GL09, GL10), every documented parameter exists, in the signature's order, with
# a type written the numpydoc way (PR02-PR06, PR08-PR10), and the Returns and Yields sections are
# well formed (RT05, YD01). Left out, with why: PR01 and RT01 package-wide (many
# internal helpers are described in prose; the test holds them for the top-level API only),
# PR07/RT03 (a self-explanatory parameter or return value needs no sentence), SS05/SS06 (the
# summaries are noun phrases, some two lines long), GL01/GL02 (the project's quote placement),
# and ES01, EX01, SA01 (extended summary, examples and See Also everywhere would be boilerplate).
# Module constants (upper case; the class FLC is not one) and type aliases are documented by a
# ``#:`` comment (prose, not a numpydoc docstring), and names imported from third-party modules
# by their own project.
# numpydoc drops a first parameter named ``cls`` (a classmethod's, it assumes), so the
# documented ``cls`` of ``schema.section(cls, ...)`` reads as unknown (PR02). A section's first
# docstring line is written into every scenario file (scenario_to_toml), the committed reports/
# included, so the two that start with a formula (SS02) keep it.
numpydoc_validation_exclude = {
    r"\.(?!FLC$)[A-Z][A-Z0-9_]*$", r"\.ForceFn$", r"\.(PillowWriter|FuncAnimation|brentq)$",
    r"\.section$", r"\.(SinusoidConfig|StepConfig)$",
}  # fmt: skip
# A NamedTuple field's docstring is Python's own ("Alias for field number 0").
numpydoc_validation_overrides = {"SS03": [r"^Alias for field number \d+$"]}
numpydoc_validation_checks = {
    "GL03", "GL05", "GL06", "GL07", "GL08", "GL09", "GL10",
    "SS01", "SS02", "SS03", "SS04",
    "PR02", "PR03", "PR04", "PR05", "PR06", "PR08", "PR09", "PR10",
    "RT05", "YD01",
}  # fmt: skip

myst_heading_anchors = 3
# No network at build time: intersphinx inventories are not fetched.
intersphinx_mapping: dict[str, tuple[str, None]] = {}
# So the types of the libraries wmrctl uses (in signatures and docstrings) have no target: they
# are the only references nitpicky lets through. A wmrctl name never is (tests/test_docstrings.py
# also checks that every dotted wmrctl name resolves).
_THIRD_PARTY = (
    "numpy", "np", "pandas", "pd", "scipy", "matplotlib", "control", "skfuzzy", "mujoco", "PIL",
    "dask", "distributed", "collections", "pathlib", "types", "typing", "dataclasses",
    "argparse", "concurrent", "multiprocessing", "contextvars", "os", "io", "tomllib",
)  # fmt: skip
nitpick_ignore_regex = [
    (r"py:.*", rf"({'|'.join(_THIRD_PARTY)})(\..*)?"),
    # A module constant's page entry exists only where it has a ``#:`` comment (autodoc
    # documents no other data), yet autosummary's tables list every one; its dotted name is
    # still checked to exist (tests/test_docstrings.py).
    (r"py:(obj|data)", r"(wmrctl(\.\w+)*\.)?[A-Z][A-Z0-9_]*"),
    # Private names (``_Check`` in a signature's annotation) have no page by design.
    (r"py:.*", r"(wmrctl(\.\w+)*\.)?_\w+"),
    # A dataclass field's annotation ``tuple[str, ...]``, which autodoc splits at its comma.
    (r"py:class", r"tuple\[.*"),
]


def _top_level_reference(app, env, node, contnode):
    """Resolve ``wmrctl.<name>`` of a lazy top-level export to where NAME is documented (its
    defining module's page): ``wmrctl/__init__.py`` binds the names on first use only."""
    target = node.get("reftarget", "")
    if node.get("refdomain") != "py" or not target.startswith("wmrctl."):
        return None
    module = wmrctl._EXPORTS.get(target.removeprefix("wmrctl."))
    if module is None:
        return None
    full = f"wmrctl{module}.{target.removeprefix('wmrctl.')}"
    py = env.get_domain("py")
    return py.resolve_xref(env, node["refdoc"], app.builder, "obj", full, node, contnode)


def setup(app):
    app.connect("missing-reference", _top_level_reference)


html_theme = "alabaster"
html_static_path: list[str] = []
