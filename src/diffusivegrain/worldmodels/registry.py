"""Methods by name: ``register`` a WorldModel class, ``get`` it back; unknown names are refused."""
from __future__ import annotations

from typing import Callable, TypeVar

from .base import WorldModel
from ..utils.errors import ProjectError

_METHODS: dict[str, type[WorldModel]] = {}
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
    try:
        return _METHODS[name]
    except KeyError:
        raise UnknownWorldModelError(f"unknown world model {name!r}; known: {', '.join(sorted(_METHODS))}") from None


def names() -> list[str]:
    return sorted(_METHODS)
