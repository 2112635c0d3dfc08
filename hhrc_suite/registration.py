"""Registration of the package's environments with gymnasium and robosuite, without importing either.

``import hhrc_suite`` must stay cheap and pure (``hhrc_suite.tasks`` loads numpy only), yet
``robosuite.make("HHRCBuild", ...)`` and ``gym.make("hhrc/Build-v0")`` must work after it:

- gymnasium 1.x has no plugin entry points (``load_plugin_envs`` was removed), and robosuite fills
  its registry only when an environment class is created;
- so each registration runs as soon as its library is importable and imported: at once if the
  library is already in ``sys.modules``, else right after the library's own ``import`` finishes,
  by a small finder on ``sys.meta_path`` (:class:`AfterImport`) that removes itself once done.

The environment classes themselves are imported lazily. gymnasium: by entry-point string at
``gym.make``. robosuite: its registry gets a :class:`LazyRobosuiteEnv` per name, which imports
:mod:`hhrc_suite.environments.robosuite_envs` at the first ``robosuite.make``; defining the classes
replaces the stand-ins with the classes (robosuite's ``EnvMeta``). The registration itself imports
none of this package's modules, so it is safe when robosuite is first imported by one of them.
"""

from __future__ import annotations

import importlib
import importlib.abc
import sys
from typing import Callable

GYM_ENVS = {
    "hhrc/BuildSymbolic-v0": "hhrc_suite.environments.symbolic:BuildSymbolicEnv",
    "hhrc/Build-v0": "hhrc_suite.environments.build_gym:BuildEnv",
}
ROBOSUITE_ENVS = ("HHRCHandover", "HHRCBuild")
ROBOSUITE_ENVS_MODULE = "hhrc_suite.environments.robosuite_envs"  # defines (and so registers) them


def register_gym_envs() -> None:
    import gymnasium as gym

    for env_id, entry_point in GYM_ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, disable_env_checker=True)


class LazyRobosuiteEnv:
    """Stands in robosuite's registry for one of our env classes until the class is defined."""

    def __init__(self, name: str):
        self.name = name

    def __call__(self, *args, **kwargs):
        from robosuite.environments.base import REGISTERED_ENVS

        importlib.import_module(ROBOSUITE_ENVS_MODULE)
        cls = REGISTERED_ENVS.get(self.name)
        if cls is None or cls is self:
            raise RuntimeError(f"{ROBOSUITE_ENVS_MODULE} did not define the robosuite env {self.name!r}")
        return cls(*args, **kwargs)

    def __repr__(self) -> str:
        return f"LazyRobosuiteEnv({self.name!r}: {ROBOSUITE_ENVS_MODULE})"


def register_robosuite_envs() -> None:
    from robosuite.environments.base import REGISTERED_ENVS

    for name in ROBOSUITE_ENVS:
        REGISTERED_ENVS.setdefault(name, LazyRobosuiteEnv(name))  # never over a class already defined


REGISTRARS: dict[str, Callable[[], None]] = {"gymnasium": register_gym_envs, "robosuite": register_robosuite_envs}


class RegisteringLoader(importlib.abc.Loader):
    """Runs the real loader, then ``callback`` (the module is complete by then)."""

    def __init__(self, loader, callback: Callable[[], None]):
        self.loader, self.callback = loader, callback

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module) -> None:
        # the module sees its real loader (importlib.resources and friends ask it)
        module.__loader__ = self.loader
        if module.__spec__ is not None:
            module.__spec__.loader = self.loader
        self.loader.exec_module(module)
        self.callback()


class AfterImport(importlib.abc.MetaPathFinder):
    """A ``sys.meta_path`` finder that calls ``callbacks[name]()`` once top-level module ``name`` is imported.

    It finds nothing itself: it asks the finders after it for the module's spec and wraps the loader.
    """

    def __init__(self, callbacks: dict[str, Callable[[], None]]):
        self.pending = dict(callbacks)

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in self.pending:
            return None
        for finder in list(sys.meta_path):
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None:
                break
        else:
            return None  # not installed: the import fails as it would without us
        if spec.loader is not None:
            # fired only when the module is executed: a probe (importlib.util.find_spec) changes nothing
            spec.loader = RegisteringLoader(spec.loader, lambda: self.fire(fullname))
        return spec

    def fire(self, name: str) -> None:
        callback = self.pending.pop(name, None)
        if not self.pending:
            self.uninstall()
        if callback is not None:
            callback()

    def install(self) -> None:
        if self.pending and self not in sys.meta_path:
            sys.meta_path.insert(0, self)

    def uninstall(self) -> None:
        if self in sys.meta_path:
            sys.meta_path.remove(self)


HOOK: AfterImport | None = None


def register_all() -> None:
    """Register now with the libraries already imported; with the others right after they are imported."""
    global HOOK
    later = {}
    for name, register in REGISTRARS.items():
        if name in sys.modules:
            register()
        else:
            later[name] = register
    if HOOK is not None:
        HOOK.uninstall()
    HOOK = AfterImport(later)
    HOOK.install()
