"""require_inputs: one line naming the missing file and the stage to run first."""
import subprocess
import sys

import pytest

from diffusivegrain.utils import MissingInputError, require_inputs


def test_missing_and_empty_inputs_name_file_and_stage(tmp_path):
    ok = tmp_path / "manifest.json"
    ok.write_text("{}")
    empty = tmp_path / "robot.h5"
    empty.touch()
    require_inputs("augment", {ok: "capture"})
    with pytest.raises(MissingInputError) as e:
        require_inputs("augment", {ok: "capture", empty: "convert"})
    assert e.value.message == f"augment: error: {empty} is empty (run `dvc repro convert` first)"
    with pytest.raises(MissingInputError) as e:
        require_inputs("train_env", {tmp_path / "manipulator.h5": "convert"})
    assert "manipulator.h5 not found (run `dvc repro convert` first)" in e.value.message


def test_a_script_exits_with_one_line_and_no_traceback(tmp_path):
    code = ("from diffusivegrain.utils import require_inputs\n"
            f"require_inputs('train_robot', {{'{tmp_path}/robot_augmented.h5': 'augment'}})\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 1
    assert p.stderr.strip().splitlines() == [
        f"train_robot: error: {tmp_path}/robot_augmented.h5 not found (run `dvc repro augment` first)"]
