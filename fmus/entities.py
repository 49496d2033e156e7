"""The registry of cosot's entities: name -> a function returning its spec.

`cosot build [NAME...]` builds from here. Factories are functions so that
listing the registry costs nothing and one entity's heavy setup (a robot
model, a Modelica compilation) runs only when that entity is built.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..models import modelica as _modelica_package
from .spec import EntitySpec

MODELICA = Path(_modelica_package.__file__).resolve().parent


def admittance() -> EntitySpec:
    """The 6D admittance of paper 000 eq. 11 (models/modelica/Admittance.mo)."""
    from .modelica import spec_from_modelica

    return spec_from_modelica(MODELICA / "Admittance.mo", "Admittance", "admittance")


def human() -> EntitySpec:
    """A human leader's hand trajectory (models/modelica/HumanOperator.mo)."""
    from .modelica import spec_from_modelica

    return spec_from_modelica(MODELICA / "HumanOperator.mo", "HumanOperator", "human", default_stop=20.0)


def coupling() -> EntitySpec:
    """The soft wrist coupling of DESIGN.md §2 without the robot: the wrench a leader's hand exerts
    on a follower's hand through a spring-damper (models/modelica/WristCoupling.mo)."""
    from .modelica import spec_from_modelica

    return spec_from_modelica(MODELICA / "WristCoupling.mo", "WristCoupling", "coupling")


ENTITIES: dict[str, Callable[[], EntitySpec]] = {
    "admittance": admittance,
    "coupling": coupling,
    "human": human,
}


def spec(name: str) -> EntitySpec:
    try:
        factory = ENTITIES[name]
    except KeyError:
        known = ", ".join(sorted(ENTITIES))
        raise KeyError(f"no entity named '{name}' (known: {known})") from None
    return factory()
