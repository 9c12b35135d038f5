"""The package list in pyproject.toml matches the folders on disk (setuptools needs every subpackage)."""

from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = conf["package-dir"]
    on_disk = set()
    for pkg, folder in mapping.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            if "__pycache__" in rel.parts:
                continue
            on_disk.add(".".join([pkg, *rel.parts]) if rel.parts else pkg)
    assert on_disk == set(conf["packages"])


def test_entry_points_name_existing_modules():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    mapping = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    for group in ("kegon.components", "kegon.benchmarks"):
        for name, target in conf["entry-points"][group].items():
            module = target.split(":")[0]
            for pkg, folder in mapping.items():
                if module.startswith(pkg):
                    rest = module[len(pkg) :].lstrip(".").split(".") if module != pkg else []
                    base = ROOT / folder / Path(*rest) if rest else ROOT / folder
                    assert base.with_suffix(".py").exists() or (base / "__init__.py").exists(), (name, target)


def test_no_module_over_500_lines_and_no_function_over_60():
    """The size limits the project keeps (framework and components): a module reads in one sitting, a
    function on one screen."""
    import ast

    root = Path(__file__).resolve().parents[1]
    long_modules, long_functions = [], []
    for path in sorted([*root.glob("framework/*.py"), *root.glob("components/*/*.py")]):
        text = path.read_text()
        if text.count("\n") > 500:
            long_modules.append(f"{path.relative_to(root)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 60:
                long_functions.append(f"{path.relative_to(root)}:{node.lineno} {node.name}")
    assert not long_modules and not long_functions, long_modules + long_functions
