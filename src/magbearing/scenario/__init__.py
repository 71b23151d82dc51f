"""Scenarios: one TOML file describing a complete simulation run.

Load with :func:`load_scenario` (file) or :func:`load_scenario_text`; write with
:func:`dump_scenario`. Every bad input raises :class:`ScenarioError` (a
``ValueError``) with a one-line message naming the key path, the value and the
allowed range.
"""

from magbearing.scenario.load import (dump_scenario, load_scenario, load_scenario_text,
                                      scenario_from_dict)
from magbearing.scenario.schema import (Actuators, AngleSensor, BSMPlant, ConstantSpeed,
                                        ControllerSpec, CurrentSensor, Disturbance,
                                        HeartbeatSpeed, InitialState, PlantSpec, PositionSensor,
                                        RampSpeed, Scenario, ScenarioError, Sensors,
                                        SimulationSpec, SpeedProfile, SpeedSensor, Window)

__all__ = ["Actuators", "AngleSensor", "BSMPlant", "ConstantSpeed", "ControllerSpec",
           "CurrentSensor", "Disturbance", "HeartbeatSpeed", "InitialState", "PlantSpec",
           "PositionSensor", "RampSpeed", "Scenario", "ScenarioError", "Sensors", "SimulationSpec",
           "SpeedProfile", "SpeedSensor", "Window", "dump_scenario", "load_scenario", "load_scenario_text",
           "scenario_from_dict"]

from magbearing.plants.ems_wheel.scenario import EMSScenario  # noqa: E402  (EMS wheel scenarios)

__all__ += ["EMSScenario"]
