"""The registry of cosot's entities: name -> where its factory is, and nothing of its internals.

`cosot build [NAME...]` builds from here. A factory is named by its import path
and imported only when that entity is built, so listing the registry costs
nothing and one entity's heavy set-up (a robot model, a Modelica compilation)
runs only for that entity. Each factory returns a :class:`~cosot.models.entity.Entity`
that declares everything itself: ports, parameters, kernel, substep, default
experiment and its command parser (``Entity.commands``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable

from ..models.entity import Entity


@dataclass(frozen=True)
class Registered:
    """``factory``: "module:function" returning the entity; ``commands``: "module:function" parsing its
    ``parsecmd`` strings (the same function as the entity's ``commands``), importable without the factory."""

    factory: str
    commands: str | None = None

    def load(self, what: str = "factory") -> Callable:
        module, _, name = getattr(self, what).partition(":")
        return getattr(importlib.import_module(module), name)


REGISTRY: dict[str, Registered] = {
    "admittance": Registered("cosot.models.modelica.entities:admittance"),
    "coupling": Registered("cosot.models.modelica.entities:coupling"),
    "grip": Registered("cosot.models.interaction.frames:grip_entity"),
    "hand_reference": Registered("cosot.models.interaction.frames:hand_reference_entity"),
    "footsteps": Registered("cosot.models.walking.footsteps:footstep_decider_entity"),
    "human": Registered("cosot.models.modelica.entities:human"),
    "pg": Registered("cosot.models.walking.pg:pattern_generator_entity", "cosot.models.walking.parsecmd:pg_commands"),
    "reach_target": Registered("cosot.models.wbc.target:entity"),
    "robot": Registered("cosot.fmus.plant:robot_spec"),
    "sot": Registered("cosot.models.sot:walking_entity"),
    "stabilizer": Registered("cosot.models.walking.stabilizer:stabilizer_entity"),
    "wbc": Registered("cosot.models.wbc:entity"),
}


def _factory(name: str) -> Callable[[], Entity]:
    def make() -> Entity:
        return REGISTRY[name].load()(name)

    make.__name__ = name
    make.__doc__ = f"The '{name}' entity ({REGISTRY[name].factory})."
    return make


ENTITIES: dict[str, Callable[[], Entity]] = {name: _factory(name) for name in REGISTRY}
"""name -> a function of no argument returning the entity."""


def _parser(name: str) -> Callable[[str], dict]:
    def parse(text: str) -> dict:
        return REGISTRY[name].load("commands")(text)

    parse.__name__ = f"{name}_commands"
    return parse


COMMAND_PARSERS: dict[str, Callable[[str], dict]] = {n: _parser(n) for n, r in REGISTRY.items() if r.commands}
"""Model name -> parser of its ``parsecmd`` strings (for orchestrator.plan)."""


def spec(name: str) -> Entity:
    """The entity registered as ``name``; a KeyError lists the known names."""
    try:
        factory = ENTITIES[name]
    except KeyError:
        known = ", ".join(sorted(ENTITIES))
        raise KeyError(f"no entity named '{name}' (known: {known})") from None
    return factory()


def register(name: str, factory: str, commands: str | None = None) -> None:
    """Add an entity to the registry for this process (``factory`` and ``commands`` as in :class:`Registered`):
    how an entity outside this tree is built with :func:`spec` and named by a graph file's ``fmu = name``."""
    if not name.isidentifier():
        raise ValueError(f"entity name '{name}' must be an identifier (letters, digits, _)")
    if ":" not in factory:
        raise ValueError(f"factory '{factory}' must be 'module:function'")
    REGISTRY[name] = Registered(factory, commands)
    ENTITIES[name] = _factory(name)
    if commands:
        COMMAND_PARSERS[name] = _parser(name)
