"""Control loops: delay line, fringe sensor, OPD controller and the fringe-tracking loop simulation.

Seed paper §3.2.1: FSU (FINITO) measures the OPD, the OPD controller (OPDC) turns it into a command to the
delay line (carriage + piezo). Models here are documented proposals where the hardware data are not public
(``docs/physics.md`` §4.2).

Typed parameters (frozen dataclasses, built by ``from_config(slice)`` from the config sections, schema defaults):
:class:`DelayLine` (``control.delay_line``), :class:`Controller` (``control.controller``),
:class:`FringeSensorConfig` (``control.fringe_sensor``, which builds the sensor model :class:`FringeSensor` once
the photons per sample are known) and :class:`ScanModulation` (``control.scan_modulation``). The loop as one
system is :class:`FringeTracker` (sensor, controller, delay line, simulation rate, reference arm, acquisition),
taken by :func:`simulate_fringe_tracking`, :func:`loop_transfer_functions` and :func:`loop_margins`.

Single-mode FINITO flux (issue 13): :mod:`imod.control.injection` (each arm's H-band fibre coupling per sample),
:func:`fringe_snr` and :func:`lock_state` (loss of lock and re-lock), :mod:`imod.control.limiting` (locked
fraction against the H magnitude, :func:`limiting_magnitude`).

Library code imports from the concrete modules (``imod.control.loop`` ...), not from this package.
"""

from imod.exports import lazy_exports

_EXPORTS = {
    "BlockResponse": "imod.control.delay_line",
    "Controller": "imod.control.controller",
    "DEFAULT_DESIGN_NOTE": "imod.control.controller",
    "DelayLine": "imod.control.delay_line",
    "FringeSensor": "imod.control.fringe_sensor",
    "FringeSensorConfig": "imod.control.fringe_sensor",
    "FringeTracker": "imod.control.controller",
    "ScanModulation": "imod.control.loop",
    "add_scan_modulation": "imod.control.loop",
    "atmospheric_coupling": "imod.control.limiting",
    "beam_state_coupling": "imod.control.injection",
    "block_response": "imod.control.delay_line",
    "decimation": "imod.control.controller",
    "delay_line_model": "imod.control.delay_line",
    "delay_line_parameters_doc": "imod.control.delay_line",
    "frequency_response": "imod.control.controller",
    "fringe_snr": "imod.control.fringe_sensor",
    "fsu_pupil_field": "imod.control.injection",
    "limiting_magnitude": "imod.control.limiting",
    "lock_state": "imod.control.fringe_sensor",
    "locked_fraction_vs_magnitude": "imod.control.limiting",
    "loop_margins": "imod.control.controller",
    "loop_transfer_functions": "imod.control.controller",
    "opd_controller": "imod.control.controller",
    "period_mean": "imod.control.injection",
    "piezo_minus3db_frequency_hz": "imod.control.delay_line",
    "sensor_rate_plant": "imod.control.controller",
    "simulate_fringe_tracking": "imod.control.loop",
    "steady_state": "imod.control.delay_line",
    "tilt_coupling": "imod.control.injection",
    "wrap_phase": "imod.control.fringe_sensor",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
