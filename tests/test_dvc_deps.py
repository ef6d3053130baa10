"""Every DVC stage lists all the project code its script imports, so an edit there reruns it.

The import closure of ``pipeline/<stage>.py`` is computed statically (ast: absolute
``diffusivegrain`` imports and relative ones, followed module by module, function-level imports
included); each module file must lie under one of the stage's deps.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"


def _module_file(name: str) -> Path | None:
    p = SRC.joinpath(*name.split("."))
    if p.with_suffix(".py").is_file():
        return p.with_suffix(".py")
    if (p / "__init__.py").is_file():
        return p / "__init__.py"
    return None


def _package_of(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    else:
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    pkg = _package_of(path) if path.is_relative_to(SRC) else ""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "diffusivegrain"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "diffusivegrain":
                continue
            out.add(mod)
            out |= {f"{mod}.{a.name}" for a in node.names}  # submodules imported by name
    return out


def import_closure(script: Path) -> set[Path]:
    files: set[Path] = set()
    todo = [script]
    while todo:
        f = todo.pop()
        for name in _imports(f):
            parts = name.split(".")
            for i in range(1, len(parts) + 1):  # every package on the way is imported too
                mf = _module_file(".".join(parts[:i]))
                if mf is not None and mf not in files:
                    files.add(mf)
                    todo.append(mf)
    return files


def _stages():
    d = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    for name, st in d["stages"].items():
        m = re.search(r"python (pipeline/\S+\.py)", st["cmd"])
        if m:
            yield name, ROOT / m.group(1), [str(x) if isinstance(x, str) else next(iter(x)) for x in st.get("deps", [])]


@pytest.mark.parametrize("name,script,deps", list(_stages()), ids=lambda v: v if isinstance(v, str) else "")
def test_stage_deps_cover_its_import_closure(name, script, deps):
    covered = [ROOT / d for d in deps]
    missing = sorted(str(f.relative_to(ROOT)) for f in import_closure(script) | {script}
                     if not any(f == c or c in f.parents for c in covered))
    assert not missing, f"dvc.yaml stage {name!r}: deps miss {missing}"


def test_the_closure_follows_relative_and_function_level_imports():
    got = {str(p.relative_to(SRC)) for p in import_closure(ROOT / "pipeline" / "pack_worldmodels.py")}
    assert "diffusivegrain/worldmodels/diffusive_grain.py" in got  # via the package __init__
    assert "diffusivegrain/vision/poses.py" in got  # relative imports, two levels down
    assert "diffusivegrain/datasets/h5io.py" in got  # imported inside InputSpec.from_h5


def test_every_stage_keeps_its_outputs_and_lock_entry_per_size():
    """Each stage is a one-item matrix over ${size} (dvc.lock: one entry per stage and size) and
    every path it writes or reads from the pipeline lies in a size's folder. Two committed inputs
    are shared by every size, so that a new size needs no folder of its own before its first run:
    raw_real (real-rig sessions) and reports/feasibility (the upper bound measured apart)."""
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    for name, st in stages.items():
        assert st.get("matrix") == {"size": ["${size}"]}, f"dvc.yaml stage {name!r}: matrix: {{size: [${{size}}]}}"
        paths = [next(iter(x)) if isinstance(x, dict) else x for key in ("outs", "metrics", "plots")
                 for x in st.get(key, [])] + [d for d in st.get("deps", []) if not d.startswith(("src/", "pipeline/"))]
        unsized = [p for p in paths if "${size}" not in p and p not in ("raw_real", "reports/feasibility")]
        assert not unsized, f"dvc.yaml stage {name!r}: paths outside the size's folder: {unsized}"
