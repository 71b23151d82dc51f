"""Frozen, unit-annotated parameter sets."""

from magbearing.params.base import ParameterError, describe, load_parameter_set, parameter_set_notes
from magbearing.params.bsm import BSMParams, default_bsm_params

__all__ = ["BSMParams", "ParameterError", "default_bsm_params", "describe", "load_parameter_set",
           "parameter_set_notes"]
