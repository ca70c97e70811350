"""The code's shape: the studies are a small framework and one package per world, no
study imports another, and no two modules import each other."""

import ast
from pathlib import Path

import pytest

from studies._app.registry import STUDIES, all_studies

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hmmskill", "studies")


def module_names() -> dict[str, Path]:
    """Every module of the two packages: dotted name -> file."""
    names = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            if "__pycache__" in path.parts or "conf" in path.relative_to(ROOT).parts:
                continue
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            names[".".join(parts)] = path
    return names


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The modules of the two packages that ``name`` imports anywhere in its file (at
    the top, in a function, under TYPE_CHECKING), relative imports resolved."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            # ``from pkg import mod`` imports the module pkg.mod where there is one
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                       for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # a name inside a module
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    names = module_names()
    return {name: imports_of(name, path, set(names)) for name, path in names.items()}


def test_the_studies_folder_is_the_framework_and_one_package_per_world():
    entries = {p.name for p in (ROOT / "studies").iterdir() if p.name != "__pycache__"}
    framework = {"__init__.py", "__main__.py", "docs.py", "conf", "_app"}
    worlds = {target.split(":")[0].split(".")[1] for target in STUDIES.values()}
    assert worlds == {"toy", "driving", "sigma", "sm2", "own_data", "benchmark"}
    assert entries == framework | worlds


def test_the_registry_names_every_study_by_its_schema():
    studies = all_studies()
    assert list(studies) == list(STUDIES)
    for name, study in studies.items():
        assert study.schema.name == name
        assert callable(study.run) and callable(study.blueprint)


def test_a_registry_entry_whose_schema_has_another_name_is_refused(monkeypatch):
    from studies._app import registry

    monkeypatch.setitem(registry.STUDIES, "toy", STUDIES["rank"])
    registry.all_studies.cache_clear()
    try:
        with pytest.raises(TypeError, match=r"STUDIES\['toy'\].*schema's name is 'rank'"):
            registry.all_studies()
    finally:
        monkeypatch.undo()
        registry.all_studies.cache_clear()
    assert registry.all_studies()["toy"].schema.name == "toy"


def test_no_module_imports_a_study():
    """A study's module is the registry's alone: what two studies share lives in a
    module of its own (``own_data/data.py``, ``driving/drives.py``, ...)."""
    study_modules = {target.split(":")[0] for target in STUDIES.values()}
    graph = import_graph()
    offenders = {name: sorted(targets & study_modules) for name, targets in graph.items()
                 if targets & study_modules}
    assert offenders == {}


def test_no_two_modules_import_each_other():
    graph = import_graph()
    pairs = sorted({tuple(sorted((a, b))) for a, targets in graph.items() for b in targets
                    if a in graph.get(b, ())})
    assert pairs == []


def test_the_import_graph_sees_relative_and_late_imports():
    """The graph the layout tests read: a relative import, a late one in a function,
    ``from package import module``."""
    graph = import_graph()
    assert "studies._app.config" in graph["studies.own_data.data"]      # from .._app.config
    assert "studies._app.run" in graph["studies.sm2.study"]             # from .._app.run
    assert "hmmskill._kernels_numba" in graph["hmmskill.hmm"]           # inside a method
    assert "studies._app.runfolder" in graph["studies._app.run"]        # from .runfolder
