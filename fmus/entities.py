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


def from_description(desc, *, substep: str | None = None, default_stop: float = 10.0) -> EntitySpec:
    """An entity spec from a models/ description (ports, parameters, casadi kernel): one field each."""
    from .spec import CasadiKernel, Parameter, Port

    return EntitySpec(
        name=desc.name,
        description=desc.description,
        inputs=tuple(Port(p.name, p.size, p.unit, p.description, p.start) for p in desc.inputs),
        outputs=tuple(Port(p.name, p.size, p.unit, p.description) for p in desc.outputs),
        parameters=tuple(Parameter(p.name, p.size, p.unit, p.start, p.min, p.max, p.tunable, p.description)
                         for p in desc.parameters),
        kernel=CasadiKernel(desc.kernel.init, desc.kernel.step, desc.kernel.output, substep=substep),
        default_step=desc.default_step,
        default_stop=default_stop,
    )


def pg() -> EntitySpec:
    """The walking pattern generator of paper 001 III (models/walking/pattern_generator.py).

    Its step advances one control tick; a doStep of h runs h / tick of them."""
    from ..models.walking import pattern_generator_entity

    return from_description(pattern_generator_entity("pg"), substep="tick", default_stop=12.0)


def footsteps() -> EntitySpec:
    """The footstep decider of paper 001 V (eq. 6 and the SafeArea), models/walking/footsteps.py."""
    from ..models.walking import footstep_decider_entity

    return from_description(footstep_decider_entity("footsteps"))


def sot() -> EntitySpec:
    """The Stack of Tasks (paper 000), the walking stack of paper 001 VI-A (models/sot/stacks/walking.toml)."""
    from ..models.sot import walking_entity

    return from_description(walking_entity("sot"))


def stabilizer() -> EntitySpec:
    """The walking stabilizer: foot damping and a DCM/ZMP regulator of the CoM (models/walking/stabilizer.py)."""
    from ..models.walking.stabilizer import stabilizer_entity
    return from_description(stabilizer_entity("stabilizer"))


def robot() -> EntitySpec:
    """Talos in MuJoCo: the robot plant (fmus/plant)."""
    from .build import build_root
    from .plant import robot_spec

    return robot_spec(build_root())


def pg_commands(text: str) -> dict[str, list[float]]:
    """`parsecmd` of the pattern generator (paper 000's `pg.parsecmd :singlesupporttime 0.780`):
    the commands' parameters, with the preview gains recomputed for the new height and tick."""
    from ..models.walking import parse_pg_commands, pg_parameter_values

    changed = parse_pg_commands(text)
    values = pg_parameter_values(**changed)
    derived = {"preview_gain_integral", "preview_gain_state", "preview_moments", "initial_footprint_count"}
    return {k: v.tolist() for k, v in values.items() if k in changed or k in derived}


COMMAND_PARSERS: dict[str, Callable[[str], dict]] = {"pg": pg_commands}

ENTITIES: dict[str, Callable[[], EntitySpec]] = {
    "admittance": admittance,
    "coupling": coupling,
    "footsteps": footsteps,
    "human": human,
    "pg": pg,
    "robot": robot,
    "sot": sot,
    "stabilizer": stabilizer,
}


def spec(name: str) -> EntitySpec:
    try:
        factory = ENTITIES[name]
    except KeyError:
        known = ", ".join(sorted(ENTITIES))
        raise KeyError(f"no entity named '{name}' (known: {known})") from None
    return factory()
