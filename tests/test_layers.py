"""The package's layers import one way, down (gen/__init__.py lists them): every import in gen/ and
bench/, at module level or inside a function, is read from the source and checked."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Top first; a module may import its own layer or any below it, never one above.
LAYERS = ["cli", "bench analysis", "evidence", "library", "kit", "symbolic", "arm", "base"]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names.split()}
# The package root is the public API (`load`, `HybridgenError`): it stands with the loader.
RANK[""] = RANK["library"]
RANK["__main__"] = RANK["cli"]  # `python -m hybridgen`
SOURCES = {"gen": "hybridgen", "bench": "hybridgen.bench"}


def _modules():
    for folder, package in SOURCES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            yield path, ".".join((package, *parts)), path.name == "__init__.py"


def _layer(module: str) -> str:
    """'hybridgen.kit.emit' -> 'kit'; 'hybridgen' -> ''."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path, module: str, is_package: bool):
    """(line, imported hybridgen module) for every import in the file."""
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "hybridgen":
                    yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "hybridgen":
                continue
            if _layer(target) == "":  # `from hybridgen import kit` names sub-packages
                for alias in node.names:
                    name = alias.name
                    yield node.lineno, f"hybridgen.{name}" if name in RANK else target
            else:
                yield node.lineno, target


def test_every_module_is_in_a_layer():
    unplaced = [m for _, m, _ in _modules() if m != "hybridgen" and _layer(m) not in RANK]
    assert not unplaced, f"modules outside the layers of gen/__init__.py: {unplaced}"


def test_imports_run_down_the_layers():
    upward = []
    for path, module, is_package in _modules():
        for line, target in _imports(path, module, is_package):
            here, there = _layer(module), _layer(target)
            if module == "hybridgen" or here == there:
                continue
            if RANK[there] < RANK[here]:
                where = f"{path.relative_to(ROOT)}:{line}"
                upward.append(f"{where}: {module} ({here}) imports {target} ({there})")
    assert not upward, "imports up the layers:\n" + "\n".join(upward)


@pytest.mark.parametrize("layer", sorted(set(RANK) - {"", "__main__", "bench"}))
def test_sub_package_faces_import_nothing(layer):
    """Importing a sub-package costs nothing: its __init__ is a docstring (the public API is the
    package root's)."""
    tree = ast.parse((ROOT / "gen" / layer / "__init__.py").read_text())
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]


def test_the_check_sees_an_upward_import(tmp_path):
    """The reader resolves relative imports, including those inside functions."""
    source = tmp_path / "m.py"
    source.write_text("def f():\n    from ..cli import app\n")
    assert list(_imports(source, "hybridgen.kit.emit", False)) == [(2, "hybridgen.cli")]
