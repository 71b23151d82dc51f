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
    "plot_speed_cascade": "order_plots",
}
__all__ = sorted(_ORDER_EXPORTS)


def __getattr__(name: str):
    """The order-tracking names, from their modules on first use."""
    if name in _ORDER_EXPORTS:
        from importlib import import_module

        return getattr(import_module(f"magbearing.analysis.{_ORDER_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'magbearing.analysis' has no attribute {name!r}")
