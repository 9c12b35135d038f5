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
