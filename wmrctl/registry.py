"""The controller registry: every controller wmrctl knows, by name, resolved at call time.

A controller is a :class:`wmrctl.controllers.Controller` (one object, usually defined in one
file). The six built-ins register themselves exactly as a user's controller does, so no engine,
command or analysis knows any controller by name: they ask this registry.

Three ways in:

* Python: ``wmrctl.register_controller(spec)``.
* A third-party package: an entry point in the group ``wmrctl.controllers`` of its own
  ``pyproject.toml``, naming a :class:`~wmrctl.controllers.Controller` object (or a module that
  registers its controllers when imported)::

      [project.entry-points."wmrctl.controllers"]
      my_law = "my_package.my_law:CONTROLLER"

* A plain file or module, from the command line: ``wmrctl --plugin my_law.py compare ...``
  (:func:`load_plugin`).

The registry sits with the controllers, above the scenario: it imports the controllers'
interface and the built-ins, which import nothing of it (its errors are
:mod:`wmrctl.controller_errors`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
import threading
from pathlib import Path

from .controller_errors import PluginError, UnknownControllerError, UserCodeError
from .scenario.suggest import suggest

__all__ = [
    "ENTRY_POINT_GROUP",
    "PluginError",
    "UserCodeError",
    "check_controller",
    "UnknownControllerError",
    "controller_names",
    "default_controllers",
    "paper_roles",
    "controllers",
    "get_controller",
    "load_plugin",
    "register_controller",
    "resolve_names",
    "unregister_controller",
]

#: Entry-point group of third-party controllers.
ENTRY_POINT_GROUP = "wmrctl.controllers"

_REGISTRY: dict = {}
_STATE = {"builtins": False, "entry_points": False, "ready": False, "depth": 0}
#: Held while the built-ins and entry points load. Re-entrant: a built-in's import may ask the
#: registry again from the same thread. Without it, threads that first use the registry
#: together (the lock-step tuning's seed threads in a fresh Dask worker) found the flags set
#: and the registry still empty: "unknown controller 'fuzzy' (registered: none)".
_LOADING = threading.RLock()
_BUILTINS: dict = {}  # name -> the built-in controller object (a replacement warns)


def _ensure_loaded():
    # The built-ins first (their order is the default order of tables and figures), then any
    # installed third-party package's controllers. Imported at first use, not at the top, so
    # that importing the registry stays light (the built-ins import their laws' modules).
    if _STATE["ready"]:
        return
    with _LOADING:  # other threads wait here until the registry is complete
        _STATE["depth"] += 1
        try:
            _load()
        finally:
            _STATE["depth"] -= 1
        if _STATE["depth"] == 0:  # the outermost call: the registry is complete
            _STATE["ready"] = True


def _load():
    if not _STATE["builtins"]:
        _STATE["builtins"] = True  # set first: a built-in's import may ask the registry
        for spec in importlib.import_module("wmrctl.controllers.builtin").BUILTINS:
            register_controller(spec)
        _BUILTINS.update(_REGISTRY)
    if not _STATE["entry_points"]:
        _STATE["entry_points"] = True
        _load_entry_points()


def _load_entry_points():
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            with _prints_to_stderr():
                obj = ep.load()
        except Exception as exc:  # a broken third-party package must not take wmrctl down
            raise PluginError(
                f"entry point {ep.name!r} ({ep.value}) of group {ENTRY_POINT_GROUP}: "
                f"cannot load: {type(exc).__name__}: {exc}"
            ) from None
        _register_found(obj, f"entry point {ep.name!r}")


def _prints_to_stderr():
    """While a plug-in is imported, what it prints goes to stderr: standard output is the
    command's (``wmrctl scenario > f.toml`` must stay TOML)."""
    import contextlib

    return contextlib.redirect_stdout(sys.stderr)


def _register_found(obj, where):
    """Register ``obj`` if it is a controller (or a sequence of them); a module registers itself."""
    from .controllers.spec import Controller

    if isinstance(obj, Controller):
        found = [obj]
    elif isinstance(obj, list | tuple) and all(isinstance(c, Controller) for c in obj):
        found = list(obj)
    elif type(obj).__name__ == "module":
        # Its top-level controllers, and those of its top-level lists (CONTROLLERS = [...]).
        found = []
        for v in vars(obj).values():
            if isinstance(v, list | tuple) and v and all(isinstance(c, Controller) for c in v):
                found += [c for c in v if c not in found]
            elif isinstance(v, Controller) and v not in found:
                found.append(v)
        if not found:
            raise PluginError(f"{where}: defines no wmrctl.controllers.Controller")
    else:
        found = None
    if found is not None:
        # Registering the object already registered under its name is a no-op.
        for c in found:
            register_controller(c)
        return found
    raise PluginError(
        f"{where}: expected a wmrctl.controllers.Controller, got {type(obj).__name__}"
    )


def register_controller(spec, *, replace=False):
    """Register a controller so that every command and analysis can use it by name.

    Parameters
    ----------
    spec : wmrctl.controllers.Controller
        The controller (validated on construction; see its docstring for the contract).
    replace : bool
        Allow replacing a controller of the same name (default: a second registration of a
        name is an error, so that two plug-ins cannot silently shadow each other).

    Returns
    -------
    wmrctl.controllers.Controller
        ``spec``, so that it can be used as ``CONTROLLER = register_controller(Controller(...))``.

    Raises
    ------
    PluginError
        If ``spec`` is not a Controller, its name or TOML section is taken, or its section
        collides with a built-in section of the scenario.
    """
    from .controllers.spec import Controller
    from .scenario import STATIC_SECTIONS

    if not isinstance(spec, Controller):
        raise PluginError(f"expected a wmrctl.controllers.Controller, got {type(spec).__name__}")
    if spec.name in _REGISTRY and not replace and _REGISTRY[spec.name] is not spec:
        raise PluginError(f"controller {spec.name!r} is already registered (pass replace=True)")
    old = _REGISTRY.get(spec.name)
    if old is not None and old is not spec and _BUILTINS.get(spec.name) is old:
        # Allowed (replace=True), but never silent: every result of that name changes meaning.
        import warnings

        warnings.warn(
            f"controller {spec.name!r} replaces the built-in controller of that name "
            f"({old.label}); results named {spec.name!r} are now the plug-in's",
            stacklevel=2,
        )
    # "name" is the file's top-level key; the others are attributes of every Scenario.
    reserved = ("name", "gains", "controllers", "sections")
    if spec.section in STATIC_SECTIONS or spec.section in reserved:
        raise PluginError(
            f"controller {spec.name!r}: section [{spec.section}] is a built-in scenario section"
        )
    for other in _REGISTRY.values():
        if other.name == spec.name:
            continue
        if other.section == spec.section:
            raise PluginError(
                f"controller {spec.name!r}: section [{spec.section}] is already used by "
                f"{other.name!r}"
            )
        if other.prefix == spec.prefix:
            raise PluginError(
                f"controller {spec.name!r}: parameter prefix {spec.prefix!r} is already used by "
                f"{other.name!r}"
            )
    _REGISTRY[spec.name] = spec
    return spec


def unregister_controller(name):
    """Remove a registered controller (for tests and interactive sessions).

    Parameters
    ----------
    name : str
        A name of :func:`controller_names`.

    Raises
    ------
    UnknownControllerError
        If no controller of that name is registered.
    """
    _ensure_loaded()
    if name not in _REGISTRY:
        raise UnknownControllerError(_unknown(name))
    del _REGISTRY[name]


def _unknown(name):
    known = ", ".join(_REGISTRY) or "none"
    return f"unknown controller {name!r} (registered: {known}){suggest(name, _REGISTRY)}"


def get_controller(name):
    """The registered controller called ``name``.

    Parameters
    ----------
    name : str
        A name of :func:`controller_names`.

    Returns
    -------
    wmrctl.controllers.Controller
        Its interface object.

    Raises
    ------
    UnknownControllerError
        If no controller of that name is registered (the message lists the registered ones).
    """
    _ensure_loaded()
    if not isinstance(name, str):
        # A spec passed where a name is expected is accepted if it is the registered one.
        if getattr(name, "name", None) in _REGISTRY and _REGISTRY[name.name] is name:
            return name
        raise UnknownControllerError(_unknown(name))
    try:
        return _REGISTRY[name]
    except KeyError:
        raise UnknownControllerError(_unknown(name)) from None


def check_controller(controller):
    """The name of ``controller`` (a name or a registered Controller), checked against the registry.

    Raises
    ------
    UnknownControllerError
    """
    return get_controller(controller).name


def default_controllers():
    """The paper's pair (proposed, baseline): the default controllers of the commands.

    Returns
    -------
    tuple of str
        Those of the pair that are registered, proposed first.
    """
    _ensure_loaded()
    from .controllers.builtin import PAPER_PAIR

    return tuple(n for n in PAPER_PAIR if n in _REGISTRY)


def paper_roles():
    """``{"proposed": name, "baseline": name}``: the roles the paper's claims are about."""
    proposed, baseline = default_controllers()
    return {"proposed": proposed, "baseline": baseline}


def controller_names():
    """Names of the registered controllers, in registration order (built-ins first).

    Returns
    -------
    tuple of str
        The names, e.g. ``("fuzzy", "backstepping", ...)``.
    """
    _ensure_loaded()
    return tuple(_REGISTRY)


def controllers():
    """The registered controllers, in registration order."""
    _ensure_loaded()
    return tuple(_REGISTRY.values())


def resolve_names(text):
    """Controller names from a comma list or ``"all"``, each checked against the registry.

    Raises
    ------
    UnknownControllerError
        For a name that is not registered, or an empty list.
    """
    _ensure_loaded()
    if text.strip() == "all":
        return controller_names()
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise UnknownControllerError(
            f"empty controller name in {text!r} (registered: {', '.join(_REGISTRY)})"
        )
    for n in names:
        get_controller(n)
    if len(set(names)) != len(names):
        raise UnknownControllerError(f"controller listed twice in {text!r}")
    return tuple(names)


def load_plugin(target):
    """Load controllers from a module name (``my_package.my_law``) or a file (``my_law.py``).

    A module may register its controllers itself (``register_controller``) or just define
    :class:`~wmrctl.controllers.Controller` objects at its top level: those are registered.

    Parameters
    ----------
    target : str or path-like
        A module name, or the path of a ``.py`` file.

    Returns
    -------
    list of wmrctl.controllers.Controller
        The controllers the plug-in defines.

    Raises
    ------
    PluginError
        If the file or module cannot be found or imported, or defines no controller.
    """
    _ensure_loaded()
    target = str(target)
    before = set(_REGISTRY)
    if target.endswith(".py") or "/" in target or Path(target).is_file():
        path = Path(target)
        if not path.is_file():
            raise PluginError(f"--plugin {target}: no such file")
        # A name that is the same in every process (hash() of a str is not): a worker process
        # that is spawned, not forked, loads the plug-in again and must find its classes under
        # the name they were pickled with.
        digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:10]
        mod_name = f"wmrctl_plugin_{path.stem}_{digest}"
        if mod_name in sys.modules:
            module = sys.modules[mod_name]
        else:
            spec = importlib.util.spec_from_file_location(mod_name, path)
            if spec is None or spec.loader is None:
                raise PluginError(f"--plugin {target}: not a Python file")
            module = importlib.util.module_from_spec(spec)
            sys.modules[mod_name] = module
            try:
                with _prints_to_stderr():
                    spec.loader.exec_module(module)
            except PluginError:
                del sys.modules[mod_name]
                raise
            except Exception as exc:
                del sys.modules[mod_name]
                raise PluginError(
                    f"--plugin {target}: cannot import: {type(exc).__name__}: {exc}"
                ) from None
    else:
        try:
            with _prints_to_stderr():
                module = importlib.import_module(target)
        except ImportError as exc:
            raise PluginError(f"--plugin {target}: cannot import module: {exc}") from None
        except PluginError:
            raise
        except Exception as exc:
            raise PluginError(
                f"--plugin {target}: cannot import: {type(exc).__name__}: {exc}"
            ) from None
    found = _register_found(module, f"--plugin {target}")
    new = [c for c in found if c.name not in before]
    return new or found
