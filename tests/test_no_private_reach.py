"""No module reaches into another module's or library's private (``_name``) attributes.

A reach is ``obj._name`` (or ``getattr(obj, "_name")``) where ``obj`` is not ``self``, ``cls`` or ``super()``
(overriding robosuite's ``_load_model``-style hooks is its subclass API) and ``_name`` is not the module's own:
defined there (``def``/``class``) or set there as an attribute. The one module allowed robosuite's privates is the
adapter ``hhrc_suite/robosuite_internals.py``; ``PENDING`` lists the reaches left in modules this clean-up did
not own, so that a new reach anywhere fails, and a fixed one asks to be struck off. (Imports of private names:
``tests/test_layering.py``.)
"""

import ast
from collections import Counter
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "hhrc_suite"
ADAPTERS = {"robosuite_internals.py"}

# (module, reach) -> count, left where they are: training/ (torch internals)
PENDING = Counter({
    ("training/color_kernels.py", "torch._C._len_torch_dispatch_stack"): 1,
    ("training/color_kernels.py", "torch._C._len_torch_function_stack"): 1,
    ("training/color_kernels.py", "torch._C"): 2,
    ("training/slot_kernels.py", "torch._C._len_torch_dispatch_stack"): 1,
    ("training/slot_kernels.py", "torch._C._len_torch_function_stack"): 1,
    ("training/slot_kernels.py", "torch._C"): 2,
    ("training/networks.py", "torch._foreach_lerp_"): 1,
    ("training/networks.py", "torch.ops.aten._softmax_backward_data"): 1,
    ("training/sac.py", "torch._foreach_lerp_"): 1,
})


def is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def own_names(tree: ast.AST) -> set[str]:
    """The private names a module defines or sets (on any object: the module that sets an attribute owns it)."""
    names = set()
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(n.name)
        elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store):
            names.add(n.attr)
    return {name for name in names if is_private(name)}


def is_self(node: ast.AST) -> bool:
    return (isinstance(node, ast.Name) and node.id in ("self", "cls")) or (
        isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "super")


def reaches(source: str) -> list[str]:
    """The private reaches of one module's source, as source text (``obj._name``)."""
    tree = ast.parse(source)
    own = own_names(tree)
    out = []
    for n in ast.walk(tree):
        if isinstance(n, ast.Attribute) and is_private(n.attr) and not is_self(n.value) and n.attr not in own:
            out.append(ast.unparse(n))
        elif (isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("getattr", "setattr", "hasattr")
              and len(n.args) >= 2 and isinstance(n.args[1], ast.Constant) and isinstance(n.args[1].value, str)
              and is_private(n.args[1].value) and not is_self(n.args[0]) and n.args[1].value not in own):
            out.append(ast.unparse(n))
    return out


def package_reaches() -> Counter:
    found = Counter()
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel not in ADAPTERS:
            found.update((rel, r) for r in reaches(path.read_text()))
    return found


def test_no_module_reaches_into_private_names():
    found = package_reaches()
    new, fixed = found - PENDING, PENDING - found
    assert not new, "new private reaches (give the owner a public name, or route robosuite's through " \
        "hhrc_suite/robosuite_internals.py):\n" + "\n".join(f"{m}: {r} x{c}" for (m, r), c in sorted(new.items()))
    assert not fixed, "fixed: strike off PENDING:\n" + "\n".join(f"{m}: {r} x{c}" for (m, r), c in sorted(fixed.items()))


def test_the_check_sees_a_reach_and_lets_own_names_be():
    src = ("class A:\n    def f(self, env, other):\n        self._x = 1\n        super()._load_model()\n"
           "        env._mine = 2\n        return other._x, env._mine, env.sim.model._model, getattr(env, '_secret')\n")
    assert reaches(src) == ["env.sim.model._model", "getattr(env, '_secret')"]


def test_only_the_adapter_touches_robosuite_privates():
    """The adapter really is where the reaches went: without its exemption it would be flagged."""
    assert reaches((PACKAGE / "robosuite_internals.py").read_text()) != []
