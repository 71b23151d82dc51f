"""Analysis of runs and designs, generic over machines: angle-locked amplitudes and
spectra, the sensitivity function with its ISO 14839-3 zone, coil power, and named
python-control objects from matrices.

The names below are the public forms a kit may use (``from magbearing.analysis import
iso_zone``); the modules are ``spectrum``, ``sensitivity``, ``power`` and ``pycontrol``.
"""

from magbearing.analysis.power import coil_power
from magbearing.analysis.pycontrol import block_diagonal, named_ss, open_loop
from magbearing.analysis.sensitivity import (ZONE_LIMITS, SensitivityResult, freq_response,
                                             iso_zone, measured_sensitivity)
from magbearing.analysis.spectrum import (angle_locked_amplitudes, fft_spectrum,
                                          order_spectrum)

__all__ = ["ZONE_LIMITS", "SensitivityResult", "angle_locked_amplitudes", "block_diagonal",
           "coil_power", "fft_spectrum", "freq_response", "iso_zone", "measured_sensitivity",
           "named_ss", "open_loop", "order_spectrum"]
