"""The scenarios the mutation fuzzer starts from: short versions of shipped ones (the
slice motor with the baseline controller, with the internal model, the EMS wheel)."""

from __future__ import annotations

import re
from importlib import resources


def _shipped(name: str) -> str:
    return resources.files("magbearing").joinpath(f"scenarios/{name}.toml").read_text()


def _sub(text: str, old: str, new: str) -> str:
    if old not in text:
        raise AssertionError(f"base scenario: {old!r} not found (shipped scenario changed)")
    return text.replace(old, new, 1)


def baseline() -> str:
    t = _shipped("demo")
    t = _sub(t, "t_end = 0.2 ", "t_end = 0.02 ")
    return _sub(t, "settle_time = 0.05 ", "settle_time = 0.01 ")


def internal_model() -> str:
    t = _shipped("bsm_fig6")
    t = _sub(t, "t_end = 0.4 ", "t_end = 0.02 ")
    t = _sub(t, "harmonics = [1, 2, 3, 4]", "harmonics = [1, 2]\nschedule_points = 6")
    t = _sub(t, "regulator_off_time = 0.26 ", "regulator_off_time = 0.015 ")
    t = re.sub(r"\[\[window\]\][^\[]*", "", t)
    return _sub(t, "settle_time = 0.1 ", "settle_time = 0.01 ")


def ems() -> str:
    t = _shipped("ems_levitation")
    t = _sub(t, "t_end = 30.0 ", "t_end = 0.3 ")
    return _sub(t, "t_start = 20.0 ", "t_start = 0.2 ")


BASES = {"bsm_baseline": baseline, "bsm_internal_model": internal_model, "ems_wheel": ems}
"""Name -> TOML text of each base scenario."""
