"""Transitional: the entity model now lives in models/entity.py (this module goes once every import moved)."""

from ..models.entity import CasadiKernel, CKernel, Entity, EntityError, Parameter, Port, output_dependencies, validate

EntitySpec = Entity
SpecError = EntityError

__all__ = ["CasadiKernel", "CKernel", "Entity", "EntityError", "EntitySpec", "Parameter", "Port", "SpecError",
           "output_dependencies", "validate"]
