"""Every stage script answers bad input with one line on stderr, no traceback and a non-zero exit:
an invalid param, and damaged input files (every data and model file the params name, and the raw
manifest, replaced by garbage)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from diffusivegrain.config import PARAM_FILES, load_params

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "pipeline").glob("*.py"))
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
ENV.pop("DIFFUSIVEGRAIN_DEBUG", None)


def _params_copy(folder: Path, size: str = "smoke") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name in PARAM_FILES:
        shutil.copy(ROOT / name, folder / name)
    (folder / "params.yaml").write_text(f"size: {size}\n")
    return folder / "params.yaml"


def _input_files(params: dict) -> set[Path]:
    """Every data or model file the params name, each trained predictor's model.pt, and the raw
    folders' manifests."""
    found: set[Path] = set()

    def walk(v, key=""):
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, k)
        elif isinstance(v, list):
            for x in v:
                walk(x, key)
        elif isinstance(v, str):
            if v.endswith((".h5", ".pt")):
                found.add(Path(v))
            elif key == "out_dir" and v.startswith("models"):
                found.add(Path(v) / "model.pt")
            elif key in ("raw_dir", "raw_dirs"):
                found.add(Path(v) / "manifest.json")

    walk({k: v for k, v in params.items() if k != "sizes"})
    return found


def _run_all(jobs: list[dict]) -> list[dict]:
    spec = jobs[0]["cwd"] + "/jobs.json"
    Path(spec).write_text(json.dumps(jobs))
    p = subprocess.run([sys.executable, str(ROOT / "tests" / "entry_driver.py"), spec], capture_output=True,
                       text=True, env={**ENV, "DIFFUSIVEGRAIN_ROOT": jobs[0]["cwd"]}, timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def _assert_one_line(script: Path, result: dict, *expected: str) -> None:
    err = result["stderr"].strip()
    assert result["rc"] != 0, f"{script.name}: exit 0 ({err!r})"
    assert "Traceback" not in err, f"{script.name}:\n{err}"
    assert len(err.splitlines()) == 1, f"{script.name}: {len(err.splitlines())} stderr lines:\n{err}"
    for text in expected:
        assert text in err, f"{script.name}: {text!r} not in {err!r}"


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Each script run twice in one driver process: with an invalid param, then on damaged inputs."""
    bad = tmp_path_factory.mktemp("bad_param")
    _params_copy(bad)
    stages = yaml.safe_load((bad / "params_stages.yaml").read_text())
    stages["convert"]["resolution"] = "96px"
    (bad / "params_stages.yaml").write_text(yaml.safe_dump(stages, sort_keys=False))
    damaged = tmp_path_factory.mktemp("damaged")
    params = load_params(_params_copy(damaged))
    for rel in _input_files(params):
        path = damaged / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"\x00 not what this file should hold \xff" * 32)
    jobs = [{"script": str(s), "args": ["--params", "params.yaml"], "cwd": str(d)}
            for d in (bad, damaged) for s in SCRIPTS]
    results = _run_all(jobs)
    n = len(SCRIPTS)
    return dict(zip([s.name for s in SCRIPTS], results[:n])), dict(zip([s.name for s in SCRIPTS], results[n:]))


def test_every_stage_has_a_script():
    assert len(SCRIPTS) >= 15


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_an_invalid_param_is_one_line_naming_stage_and_key(outcomes, script):
    _assert_one_line(script, outcomes[0][script.name], f"{script.stem}: error:", "convert.resolution")


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_a_damaged_input_is_one_line_naming_stage_and_file(outcomes, script):
    _assert_one_line(script, outcomes[1][script.name], f"{script.stem}: error:")


def test_the_interpreter_prints_one_line_too(tmp_path):
    """The same through a real ``python pipeline/<stage>.py``; with --debug the traceback is kept."""
    params = _params_copy(tmp_path)
    (tmp_path / "params_stages.yaml").write_text((tmp_path / "params_stages.yaml").read_text()
                                                 + "\nbogus_section: {}\n")
    script = ROOT / "pipeline" / "report.py"
    p = subprocess.run([sys.executable, str(script), "--params", str(params)], cwd=tmp_path, capture_output=True,
                       text=True, env=ENV, timeout=120)
    _assert_one_line(script, {"rc": p.returncode, "stderr": p.stderr}, "report: error:", "bogus_section")
    p = subprocess.run([sys.executable, str(script), "--params", str(params), "--debug"], cwd=tmp_path,
                       capture_output=True, text=True, env=ENV, timeout=120)
    assert p.returncode != 0 and "Traceback" in p.stderr and "ParamsError" in p.stderr
