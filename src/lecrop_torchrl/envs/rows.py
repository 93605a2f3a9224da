"""Where the rows run: their common sideways drift along the field (a planter's wander), and the local centre line
the ground truth is measured from.

All rows of a field drift together, ``y_row(x) = row * row_spacing + drift(x)``: a smooth sum of three sines with
wavelengths around ``planting.drift_wavelength`` and random phases (fixed per scenario seed), scaled so that its
largest excursion over the row is ``planting.drift_amplitude``. Lane offsets and headings are measured from the
lane's local centre line, ``lane_center + drift(x)``, and its local direction, ``atan(drift'(x))``.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from lecrop_torchrl.envs.scenario import Scenario

_WAVELENGTH_FACTORS = (1.0, 0.61, 1.73)
_WEIGHTS = (1.0, 0.45, 0.6)


@dataclasses.dataclass(frozen=True)
class RowDrift:
    """``drift(x)`` (m) and its slope; the zero drift when ``amplitude`` is 0."""

    amplitude: float = 0.0
    wavenumbers: tuple[float, ...] = ()
    phases: tuple[float, ...] = ()
    weights: tuple[float, ...] = ()
    scale: float = 0.0

    @property
    def straight(self) -> bool:
        return self.amplitude == 0.0

    def offset(self, x):
        """Sideways drift (m) of every row at world ``x`` (array or float)."""
        x = np.asarray(x, float)
        if self.straight:
            return np.zeros_like(x)
        return self.scale * sum(w * np.sin(k * x + p) for k, p, w in zip(self.wavenumbers, self.phases, self.weights,
                                                                          strict=True))

    def slope(self, x):
        """``d drift / dx`` at world ``x``."""
        x = np.asarray(x, float)
        if self.straight:
            return np.zeros_like(x)
        return self.scale * sum(w * k * np.cos(k * x + p) for k, p, w in zip(self.wavenumbers, self.phases,
                                                                              self.weights, strict=True))


STRAIGHT = RowDrift()


def row_drift(s: Scenario) -> RowDrift:
    """The scenario's drift (the same for every field drawn from it: it is part of the planted field)."""
    return _row_drift(float(s.planting["drift_amplitude"]), float(s.planting["drift_wavelength"]), float(s.row_length),
                      int(s.seed))


def smooth_wander(amplitude: float, wavelength: float, length: float, seed: int) -> RowDrift:
    """A wander of the rows' kind (three sines about ``wavelength``, largest excursion ``amplitude`` over
    ``length``) for anything else that meanders along the field, drawn from ``seed``."""
    return _row_drift(amplitude, wavelength, length, seed)


@functools.lru_cache(maxsize=32)
def _row_drift(amplitude: float, wavelength: float, length: float, seed: int) -> RowDrift:
    if amplitude == 0.0:
        return RowDrift()
    rng = np.random.default_rng(seed + 104729)
    ks = tuple(2 * math.pi / (wavelength * f) for f in _WAVELENGTH_FACTORS)
    phases = tuple(float(p) for p in rng.uniform(-math.pi, math.pi, len(ks)))
    unit = RowDrift(1.0, ks, phases, _WEIGHTS, 1.0)
    xs = np.linspace(-5.0, length + 5.0, int((length + 10.0) / 0.1) + 1)
    peak = float(np.abs(unit.offset(xs)).max())
    return RowDrift(amplitude, ks, phases, _WEIGHTS, amplitude / max(peak, 1e-9))
