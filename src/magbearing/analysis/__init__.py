"""Analysis of runs and designs, generic over machines: spectra, the sensitivity function
with its ISO 14839-3 zone, coil power, and named python-control objects from matrices, and
order tracking (per-harmonic amplitudes under a varying speed: window fits on the rotor
angle, detection against the measurement floor, attenuation or null, verdicts, and the
summary dictionaries every kit reports them in; the Vold-Kalman filter; order plots).

The names below are the public forms a kit may use (``from magbearing.analysis import
iso_zone``); the modules are ``spectrum``, ``sensitivity``, ``power``, ``pycontrol`` and
the order-tracking modules (``order_summary`` for the numbers of a run summary). The
speed-polynomial envelope fit ``spectrum.angle_locked_amplitudes`` is not among them: the
summaries measured per-harmonic numbers with it before order tracking, and it stays only as
the baseline that ``scripts/order_tracking_table.py`` compares the methods against.
"""

from magbearing.analysis.power import coil_power
from magbearing.analysis.pycontrol import block_diagonal, named_ss, open_loop
from magbearing.analysis.sensitivity import (ZONE_LIMITS, SensitivityResult, freq_response,
                                             iso_zone, measured_sensitivity)
from magbearing.analysis.spectrum import fft_spectrum, order_spectrum


# Order tracking (per-harmonic amplitudes under a varying speed), imported on first use so
# that importing magbearing.analysis does not load scipy.stats and matplotlib.
_ORDER_EXPORTS = {
    "OrderTrackingError": "order_input",
    "OrderAmplitudes": "order_tracking", "order_amplitudes": "order_tracking",
    "OrderTrack": "vold_kalman", "track_orders": "vold_kalman",
    "OrderDetection": "order_decisions", "detect_orders": "order_decisions",
    "OrderAttenuation": "order_decisions", "attenuation_db": "order_decisions",
    "OrderVerdict": "order_decisions", "order_verdicts": "order_decisions",
    "SpeedCascade": "order_plots", "speed_cascade": "order_plots",
    "plot_order_amplitude_vs_time": "order_plots", "plot_order_amplitude_vs_speed": "order_plots",
    "plot_speed_cascade": "order_plots", "order_figures": "order_plots",
    "WindowOrders": "order_summary", "angle_window": "order_summary",
    "window_orders": "order_summary", "orders_summary": "order_summary",
    "fit_summary": "order_summary", "attenuation_summary": "order_summary",
    "verdicts_summary": "order_summary",
}
__all__ = sorted(["ZONE_LIMITS", "SensitivityResult", "block_diagonal", "coil_power", "fft_spectrum", "freq_response", "iso_zone",
                  "measured_sensitivity", "named_ss", "open_loop", "order_spectrum",
                  *_ORDER_EXPORTS])


def __getattr__(name: str):
    """The order-tracking names, from their modules on first use."""
    if name in _ORDER_EXPORTS:
        from importlib import import_module

        return getattr(import_module(f"magbearing.analysis.{_ORDER_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'magbearing.analysis' has no attribute {name!r}")
