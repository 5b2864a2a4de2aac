"""Named bundles of parameter updates.

``realistic`` is the realism layer's documented default for "the rig as it probably was": the
full model (eq 9) with a chopper current loop, sampled control, a gap sensor with noise and a
filtered-derivative velocity. The paper gives none of these values: each is assumed, and the
reason is given beside it. They are what ``maglev-ftc reproduce`` calls the realistic model.
"""

from __future__ import annotations

from typing import Any

from .params import ParameterError, Scenario

REALISTIC: dict[str, Any] = {
    "model.plant": "full",              # eq (9), coil resistance restored
    "full.current_loop": "pi",          # chopper PI loop, crossover full.loop_bandwidth
    "full.loop_bandwidth": 1000.0,      # rad/s (assumed, ~160 Hz)
    "full.resistance": 1.0,             # Ohm (assumed; eq 9 as printed reads R = 1)
    "full.hover_mass": 200.0,           # kg (assumed)
    "limits.u_max": 440.0,              # V (assumed: a maglev on-board DC link of a few hundred volts)
    "limits.i_max": 100.0,              # A (assumed: ~2.7x the 37 A lift-off holding current)
    "control.rate_hz": 10000.0,         # Hz (assumed: a typical dSPACE suspension loop rate)
    "control.delay_steps": 1,           # one sample of computation delay (assumed)
    "sensor.noise_std": 1e-6,           # m (assumed: 1 um rms, a good eddy-current gap sensor)
    "sensor.velocity": "derivative",    # the rig differentiates the measured gap
    "sensor.derivative_cutoff_hz": 300.0,
}

PRESETS: dict[str, dict[str, Any]] = {"ideal": {}, "realistic": REALISTIC}


def apply_preset(sc: Scenario, name: str) -> Scenario:
    if name not in PRESETS:
        raise ParameterError("preset", f"must be one of {'|'.join(PRESETS)}, got {name!r}")
    return sc.with_updates(PRESETS[name])
