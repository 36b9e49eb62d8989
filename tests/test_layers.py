"""The house rules, measured from the code: imports point one way (no cycles, no import of a
higher layer from a lower one), modules stay under 500 lines and functions under 80, and each
registry names what its config allows."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import get_args

from tests.helpers import REPO

PACKAGE = REPO / "ccgp_torch"
# Lowest first: a module may import its own layer's modules and those of the layers below.
LAYERS = [
    {"errors", "files", "seeds", "polylines", "chance", "devices", "parallel", "caches"},
    {"config"},
    {"worlds"},
    {"robots"},
    {"gp", "data", "scenes"},
    {"planning", "collect", "training_rows"},
    {"viz", "report", "report_tables", "report_risk", "info", "mbm", "docs"},
    {"stages", "sweep", "ompl_log"},
    {"cli", "__init__"},
]
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(REPO).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imports(modules: dict[str, Path]) -> dict[str, set[str]]:
    """module -> the ccgp_torch modules it imports (TYPE_CHECKING imports included)."""

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        names = []
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names += [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([node.module] if node.module else []))
                names += [base] + [f"{base}.{alias.name}" for alias in node.names]
        targets = {resolve(n) for n in names if n.startswith("ccgp_torch")}
        graph[module] = {t for t in targets if t and t != module and not module.startswith(t + ".")}
    return graph


def _layer(module: str) -> int:
    top = module.split(".")[1] if "." in module else "__init__"
    (index,) = [i for i, layer in enumerate(LAYERS) if top in layer]
    return index


def test_every_module_has_a_layer():
    for module in _modules():
        _layer(module)


def test_no_import_cycles():
    graph = _imports(_modules())
    visiting, done, cycles = set(), set(), []

    def visit(module: str, stack: list[str]) -> None:
        visiting.add(module)
        for target in sorted(graph[module]):
            if target in visiting:
                cycles.append(stack[stack.index(target) :] + [target])
            elif target not in done:
                visit(target, [*stack, target])
        visiting.discard(module)
        done.add(module)

    for module in sorted(graph):
        if module not in done:
            visit(module, [module])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_imports_point_down():
    upward = [
        f"{module} imports {target}"
        for module, targets in _imports(_modules()).items()
        for target in targets
        if _layer(target) > _layer(module)
    ]
    assert not upward, "\n".join(upward)


def test_modules_and_functions_stay_small():
    too_long = []
    for module, path in _modules().items():
        text = path.read_text()
        if len(text.splitlines()) > MAX_MODULE_LINES:
            too_long.append(f"{module}: {len(text.splitlines())} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    too_long.append(f"{module}.{node.name}: {lines} lines")
    assert not too_long, "\n".join(too_long)


def test_the_validator_registry_is_the_config_s():
    from ccgp_torch.config import ValidatorConfig
    from ccgp_torch.planning.registry import VALIDATORS

    union = get_args(get_args(ValidatorConfig)[0])
    kinds = {get_args(member)[0].model_fields["kind"].default for member in union}
    assert set(VALIDATORS) == kinds
