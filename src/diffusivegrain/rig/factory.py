"""Build the rig named in params (``rig.type``)."""
from __future__ import annotations

from .base import Rig


def rig_from_params(params: dict) -> Rig:
    kind = params.get("rig", {}).get("type", "sim")
    if kind == "sim":
        from ..sim import SimConfig, SimRig

        return SimRig(SimConfig.from_dict(params.get("sim")))
    if kind == "real":
        from .real_rig import real_rig_from_params  # written against the physical devices

        return real_rig_from_params(params["rig"].get("real", {}))
    raise ValueError(f"params: rig.type must be 'sim' or 'real', got {kind!r}")
