"""params.yaml: one section per stage, plus per-size overrides.

``size`` picks one of ``sizes.paper | sizes.default | sizes.smoke``; its entries are deep-merged
over the stage sections. Switch with ``dvc exp run -S size=paper`` (or edit ``size:``).
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

SIZES = ("paper", "default", "smoke")


class ParamsError(ValueError):
    """params.yaml is malformed; the message names the key."""


def deep_merge(base: dict, override: dict, where: str = "") -> dict:
    out = copy.deepcopy(base)
    for k, v in override.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v, f"{where}{k}.")
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_params(path: str | Path = "params.yaml") -> dict[str, Any]:
    """Return params with the chosen size's overrides applied; ``params["size"]`` names it."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamsError(f"{path}: not found (run from the repo root)") from None
    if not isinstance(raw, dict):
        raise ParamsError(f"{path}: expected a mapping at top level")
    size = raw.get("size")
    if size not in SIZES:
        raise ParamsError(f"{path}: 'size' must be one of {SIZES}, got {size!r}")
    sizes = raw.get("sizes", {})
    if size not in sizes:
        raise ParamsError(f"{path}: 'sizes.{size}' is missing")
    base = {k: v for k, v in raw.items() if k not in ("size", "sizes")}
    unknown = set(sizes[size]) - set(base)
    if unknown:
        raise ParamsError(f"{path}: 'sizes.{size}' overrides unknown section(s) {sorted(unknown)}")
    merged = deep_merge(base, sizes[size])
    merged["size"] = size
    return merged
