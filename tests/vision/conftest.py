from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("dg_rawdata", Path(__file__).parents[1] / "datasets" / "rawdata.py")
_raw = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_raw)


@pytest.fixture(scope="session")
def vision_raw(tmp_path_factory):
    return _raw.capture_tiny(tmp_path_factory.mktemp("vraw") / "raw")
