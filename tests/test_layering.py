"""Layers (docs/design.md): the game core and the package import no physics or learning library;
registration still works in either import order; no import cycle; no private names imported."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hhrc_suite"
HEAVY = ("robosuite", "mujoco", "gymnasium", "torch")


def run_python(code: str, timeout: float = 300) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.strip().splitlines()[-1]


LOADED = "import sys, json; print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & set(%r))))" % (HEAVY,)


@pytest.mark.parametrize("module", ["hhrc_suite", "hhrc_suite.tasks", "hhrc_suite.models.palette"])
def test_import_loads_no_physics_or_learning_library(module):
    assert json.loads(run_python(f"import {module}\n{LOADED}")) == []


def test_tasks_entry_points_stay_pure():
    """The demo and the core's submodules too (the demo once imported the environments)."""
    code = "import hhrc_suite.tasks.demo, hhrc_suite.tasks.policies, hhrc_suite.tasks.episode\n" + LOADED
    assert json.loads(run_python(code)) == []


ROBOSUITE_MAKE = """
import robosuite
from robosuite.environments.base import REGISTERED_ENVS
env = robosuite.make("HHRCBuild", robots="Panda", task="two-towers")
env.reset()
print(type(env).__name__, "HHRCHandover" in REGISTERED_ENVS)
"""


@pytest.mark.parametrize("first", ["hhrc_suite", "robosuite"])
def test_robosuite_make_after_either_import_order(first):
    second = "robosuite" if first == "hhrc_suite" else "hhrc_suite"
    assert run_python(f"import {first}\nimport {second}\n{ROBOSUITE_MAKE}") == "HHRCBuild True"


def test_robosuite_submodule_import_registers_too():
    code = "import hhrc_suite\nfrom robosuite.environments.base import REGISTERED_ENVS\nprint(sorted(k for k in REGISTERED_ENVS if k.startswith('HHRC')))"
    assert json.loads(run_python(code).replace("'", '"')) == ["HHRCBuild", "HHRCHandover"]


def test_a_probe_for_robosuite_does_not_use_up_the_registration():
    """Libraries probe with importlib.util.find_spec without importing; the import after still registers."""
    code = ("import hhrc_suite, importlib.util\nimportlib.util.find_spec('robosuite')\nimportlib.util.find_spec('gymnasium')\n"
            "import robosuite, gymnasium\nfrom robosuite.environments.base import REGISTERED_ENVS\n"
            "print('HHRCBuild' in REGISTERED_ENVS, 'hhrc/Build-v0' in gymnasium.registry)")
    assert run_python(code) == "True True"


GYM_MAKE = """
import gymnasium as gym
sym = gym.make("hhrc/BuildSymbolic-v0", task="two-towers")
sym.reset(seed=0)
phys = gym.make("hhrc/Build-v0", task="two-towers")
print(type(sym.unwrapped).__name__, type(phys.unwrapped).__name__)
"""


@pytest.mark.parametrize("first", ["hhrc_suite", "gymnasium"])
def test_gym_make_after_either_import_order(first):
    second = "gymnasium" if first == "hhrc_suite" else "hhrc_suite"
    assert run_python(f"import {first}\nimport {second}\n{GYM_MAKE}") == "BuildSymbolicEnv BuildEnv"


def test_gym_make_by_module_prefix():
    code = "import gymnasium as gym\nenv = gym.make('hhrc_suite:hhrc/BuildSymbolic-v0')\nprint(type(env.unwrapped).__name__)"
    assert run_python(code) == "BuildSymbolicEnv"


# ---- static checks over the whole package -----------------------------------------------------------
def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def resolve(node: ast.ImportFrom, here: str, is_package: bool) -> str | None:
    if node.level == 0:
        return node.module
    base = here.split(".") if is_package else here.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def module_level_imports(path: Path):
    """(ImportFrom or Import node, absolute module) for imports run when the module is imported
    (not those inside functions, which run at call time, nor under ``if TYPE_CHECKING:``)."""
    here = module_name(path)
    tree = ast.parse(path.read_text())
    stack = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            stack.extend(node.orelse)  # the body runs only under a type checker
            continue
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node, a.name
        elif isinstance(node, ast.ImportFrom):
            yield node, resolve(node, here, path.name == "__init__.py")
        else:
            stack.extend(ast.iter_child_nodes(node))


def import_graph() -> dict[str, set[str]]:
    graph = {m: set() for m in MODULES}
    for mod, path in MODULES.items():
        for node, target in module_level_imports(path):
            if not target or not target.startswith("hhrc_suite"):
                continue
            names = [a.name for a in node.names] if isinstance(node, ast.ImportFrom) else []
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
            for t in subs or [target]:
                if t != mod and t in MODULES:
                    graph[mod].add(t)
    return graph


def import_cycles(graph) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan): each holds a cycle."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []

    def visit(n):
        index[n] = low[n] = len(index)
        stack.append(n)
        on_stack.add(n)
        for m in sorted(graph.get(n, ())):
            if m not in index:
                visit(m)
                low[n] = min(low[n], low[m])
            elif m in on_stack:
                low[n] = min(low[n], index[m])
        if low[n] == index[n]:
            comp = []
            while True:
                m = stack.pop()
                on_stack.discard(m)
                comp.append(m)
                if m == n:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for n in sorted(graph):
        if n not in index:
            visit(n)
    return sorted(out)


def test_no_import_cycle_at_module_level():
    graph = import_graph()
    assert "hhrc_suite.environments.build_physics" in graph
    cycles = import_cycles(graph)
    assert cycles == [], "\n".join(" <-> ".join(c) for c in cycles)


def test_cycle_finder_finds_a_cycle():
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_a_private_name():
    bad = []
    for mod, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module != "__future__":
                bad += [f"{mod}: from {'.' * node.level}{node.module or ''} import {a.name}"
                        for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
            elif isinstance(node, ast.Import):
                bad += [f"{mod}: import {a.name}" for a in node.names
                        if any(p.startswith("_") and not p.startswith("__") for p in a.name.split("."))]
    assert bad == [], "\n".join(bad)


LIMIT_FILE, LIMIT_FUNCTION = 500, 80


def test_small_modules_and_functions():
    long_files = [f"{m}: {n} lines" for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > LIMIT_FILE]
    long_functions = []
    for mod, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > LIMIT_FUNCTION:
                    long_functions.append(f"{mod}.{node.name}: {n} lines")
    assert long_files + long_functions == [], "\n".join(long_files + long_functions)
