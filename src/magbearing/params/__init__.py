"""Frozen, unit-annotated parameters: fields with unit, range and description, named sets
in a kit's ``sets/`` folder, one-line errors."""

from magbearing.params.base import (ParameterError, describe, load_parameter_set, param,
                                    parameter_set_notes)

__all__ = ["ParameterError", "describe", "load_parameter_set", "param", "parameter_set_notes"]
