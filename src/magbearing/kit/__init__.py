"""The kit SDK: the one part of magbearing a plant kit imports."""

from magbearing.interfaces import (ControllerBinding, ControllerForm, DiscreteController,
                                   KitError, Plant, PlantKit, ReportInput, Run)
from magbearing.kit.loop import run_simulations
from magbearing.registry import (DEFAULT_MODEL, ENTRY_POINT_GROUP, broken_kits, kit_for, kit_of,
                                 kits)
