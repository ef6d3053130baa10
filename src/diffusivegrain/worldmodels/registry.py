"""Methods by name: ``register`` a WorldModel class, ``get`` it back; unknown names are refused."""
from __future__ import annotations

import importlib
from typing import Callable, TypeVar

from .base import WorldModel
from ..utils.errors import ProjectError

_METHODS: dict[str, type[WorldModel]] = {}
# registered on first use: their modules pull in more than a trained model needs (the simulator), so
# stages that only load model files do not import (or depend on) them
_ON_DEMAND = {"simulator": "diffusivegrain.worldmodels.simulator"}
W = TypeVar("W", bound=type[WorldModel])


class UnknownWorldModelError(ProjectError, KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


def register(name: str) -> Callable[[W], W]:
    """Class decorator: the method is then ``get(name)`` and its model files name it."""
    def deco(cls: W) -> W:
        if name in _METHODS and _METHODS[name] is not cls:
            raise ValueError(f"world model {name!r} is registered twice ({_METHODS[name].__name__}, {cls.__name__})")
        cls.name = name
        _METHODS[name] = cls
        return cls
    return deco


def get(name: str) -> type[WorldModel]:
    if name in _ON_DEMAND and name not in _METHODS:
        importlib.import_module(_ON_DEMAND[name])
    try:
        return _METHODS[name]
    except KeyError:
        raise UnknownWorldModelError(f"unknown world model {name!r}; known: {', '.join(names())}") from None


def names() -> list[str]:
    return sorted(set(_METHODS) | set(_ON_DEMAND))
