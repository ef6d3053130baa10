"""Names and schema of the raw trial folder. Documented in schemas/raw_trial.md."""
from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

import fastjsonschema
import jsonschema
from ..utils.errors import ProjectError

RAW_SCHEMA_VERSION = 1
TRIAL_FILE = "trial.json"  # written last: its presence (in a non-hidden folder) marks the trial complete
CALIBRATION_FILE = "calibration.json"
FRAMES_FILE = "frames.jsonl"
STEPS_FILE = "steps.jsonl"
GROUND_TRUTH_FILE = "ground_truth.jsonl"  # simulator only, for checking; never used as labels
FRAME_DIR = "frames"
MANIFEST_FILE = "manifest.json"
INCOMPLETE_DIR = ".incomplete"


class RawFormatError(ProjectError, ValueError):
    """A raw trial breaks the format. The message names the trial folder and the file or field."""

    hint = "restore it (dvc checkout) or recapture it (dvc repro capture); convert --skip-bad leaves a bad trial out"


@lru_cache(maxsize=None)
def _schemas() -> dict:
    text = resources.files("diffusivegrain").joinpath("schemas/raw_trial.schema.json").read_text()
    return json.loads(text)


@lru_cache(maxsize=None)
def _validator(kind: str):
    schema = _schemas()
    sub = {"$ref": f"#/$defs/{kind}", "$defs": schema["$defs"]}
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(sub)
    return cls(sub)


@lru_cache(maxsize=None)
def _fast_validator(kind: str):
    """The same schema compiled to Python (opening a trial about 7x faster): accepts what the reference
    validator accepts; the schema uses no keyword that differs between draft 7 and 2020-12, and
    formats are not enforced, as jsonschema does not by default."""
    sub = {"$schema": "http://json-schema.org/draft-07/schema#", "$ref": f"#/$defs/{kind}",
           "$defs": _schemas()["$defs"]}
    return fastjsonschema.compile(sub, use_formats=False)


def validate_record(kind: str, record: dict, where: str) -> None:
    """Validate a ``trial``, ``calibration``, ``frame`` or ``step`` record against the JSON schema.
    A record the compiled validator accepts is valid; one it rejects is explained by jsonschema's
    best match, which names the field."""
    try:
        _fast_validator(kind)(record)
        return
    except fastjsonschema.JsonSchemaException:
        pass
    err = jsonschema.exceptions.best_match(_validator(kind).iter_errors(record))
    if err is not None:
        path = "/".join(str(p) for p in err.absolute_path) or "<root>"
        raise RawFormatError(f"{where}: field '{path}': {err.message}")


def frame_name(index: int) -> str:
    return f"{FRAME_DIR}/{index:06d}.png"
