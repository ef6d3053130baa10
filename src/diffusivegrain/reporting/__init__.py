"""Reports: the paper's reference numbers (one file) and the tables and pages built from them."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

PAPER_REFERENCE = Path(__file__).with_name("paper_reference.yaml")


@lru_cache(maxsize=1)
def paper_reference() -> dict[str, Any]:
    """The paper's numbers, keyed by table or figure (``paper_reference.yaml``)."""
    return yaml.safe_load(PAPER_REFERENCE.read_text())
