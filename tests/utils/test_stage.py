"""run_stage: the project's typed errors as one line with what to do; --debug or the env var keep the traceback."""
import pytest

from diffusivegrain.config import ParamsError
from diffusivegrain.datasets.h5io import H5ReadError
from diffusivegrain.predictors.model_file import CheckpointError
from diffusivegrain.raw import RawFormatError
from diffusivegrain.rig.errors import DeviceTimeoutError
from diffusivegrain.utils.errors import ProjectError
from diffusivegrain.utils.stage import DEBUG_ENV, run_stage, stage_parser
from diffusivegrain.worldmodels.modelfile import WorldModelFileError
from diffusivegrain.worldmodels.spec import InputSpecError


def _raiser(e):
    def main(argv):
        stage_parser("test").parse_args(argv)
        raise e
    return main


@pytest.mark.parametrize("error, what", [
    (ParamsError("params (params_stages.yaml, size smoke): convert.resolution: must be a valid integer"),
     "fix that key"),
    (RawFormatError("raw/t1/steps.jsonl: line 3: not valid JSON"), "dvc repro capture"),
    (H5ReadError("processed/robot.h5: dataset 'frames/robot': checksum; restore it (dvc checkout ...)"),
     "dvc checkout"),
    (CheckpointError("models/env/model.pt", "<file>", "truncated (10 bytes)"), "retrain"),
    (WorldModelFileError("models/grain/grain.pt", "format", "'x' != 'y'"), "rebuild"),
    (InputSpecError("processed/experiment.h5: input spec field 'resolution' is [96, 96]"), "model's spec"),
    (DeviceTimeoutError("LSS bus", "/dev/ttyUSB0", "no reply\nfrom servo 3"), "rig.check"),
])
def test_a_typed_error_is_one_line_naming_the_stage_and_what_to_do(capsys, monkeypatch, error, what):
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    assert isinstance(error, ProjectError)
    assert run_stage("train_env", _raiser(error), ["--params", "p.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train_env: error: ") and what in err, err


def test_debug_flag_or_env_var_keeps_the_traceback(monkeypatch):
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    with pytest.raises(ParamsError):
        run_stage("x", _raiser(ParamsError("bad")), ["--debug"])
    monkeypatch.setenv(DEBUG_ENV, "1")
    with pytest.raises(ParamsError):
        run_stage("x", _raiser(ParamsError("bad")), [])


def test_a_programming_error_is_not_hidden(monkeypatch):
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    with pytest.raises(ZeroDivisionError):
        run_stage("x", _raiser(ZeroDivisionError("bug")), [])


def test_every_stage_parser_takes_params_and_debug():
    args = stage_parser("test").parse_args(["--params", "other.yaml", "--debug"])
    assert args.params == "other.yaml" and args.debug
    assert stage_parser("test").parse_args([]).params == "params.yaml"
