from __future__ import annotations

import shutil

import pytest

from diffusivegrain.datasets import ConvertConfig, convert_dataset
from .rawdata import capture_tiny

RES = 48


@pytest.fixture(scope="session")
def raw_root(tmp_path_factory):
    return capture_tiny(tmp_path_factory.mktemp("raw") / "raw")


@pytest.fixture(scope="session")
def cfg():
    return ConvertConfig(resolution=RES, workers=1, splits={"manipulator": [1, 1, 1], "robot": [1, 1, 1],
                                                            "experiment": [0, 0, 1]})


@pytest.fixture(scope="session")
def converted(raw_root, cfg, tmp_path_factory):
    out = tmp_path_factory.mktemp("processed")
    res = {d: convert_dataset(raw_root, out / f"{d}.h5", d, cfg) for d in ("manipulator", "robot", "experiment")}
    return out, res


@pytest.fixture
def raw_copy(raw_root, tmp_path):
    dst = tmp_path / "raw"
    shutil.copytree(raw_root, dst)
    return dst
