"""Radio propagation: path loss models and Nakagami-m fading, vectorised over receivers.

Every model maps a ground distance ``d`` (m, any array shape) to a mean path
loss in dB; :class:`Propagation` adds antenna gains and heights and draws the
small-scale fading of each (frame, receiver) pair.

Models
------
``free_space``
    Friis: ``PL = 20 log10(4 pi d / lambda)``. With 0 dBm, -89 dBm and
    5.890 GHz the range is ``lambda / (4 pi) * 10**(89 / 20)`` = 114 m.
``two_ray_ground``
    Friis up to the cross-over distance ``d_c = 4 pi h_t h_r / lambda``, then
    ``PL = 40 log10(d) - 20 log10(h_t h_r)`` (Rappaport, *Wireless
    Communications*, 2nd ed., eq. 4.52).
``two_ray_interference``
    The line-of-sight ray plus the ground-reflected ray summed with their
    phase difference (Sommer, Joerer, Dressler, "On the Applicability of
    Two-Ray Path Loss Models for Vehicular Network Simulation", IEEE VNC
    2012, eq. 3 to 5)::

        P_r = P_t G_t G_r (lambda / (4 pi d))**2 |1 + Gamma exp(i phi)|**2
        phi = 2 pi (d_los - d_ref) / lambda
        Gamma = (sin t - sqrt(eps_r - cos**2 t)) / (sin t + sqrt(eps_r - cos**2 t))
        sin t = (h_t + h_r) / d_ref,  cos t = d / d_ref

    with ``eps_r = 1.02`` as fitted by Sommer et al. to their measurements.
``log_distance``
    Friis up to ``reference_distance_m``, then ``10 n log10(d / d0)`` more.

Fading
------
Nakagami-m: the received power is the mean power times a Gamma(m, 1/m)
variate (mean 1), so fading does not move the mean range. ``m = 1`` is
Rayleigh; ``nakagami_m_far`` with ``nakagami_breakpoint_m`` gives the
distance-dependent shape used for vehicular links (e.g. m = 3 up to 80 m and
1.5 beyond: Killat and Hartenstein, "An empirical model for probability of
packet reception in vehicular ad hoc networks", EURASIP JWCN 2009).
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .. import validate as v
from ..errors import ConfigError

#: m/s, speed of light.
C = 299_792_458.0

MODELS = ("free_space", "two_ray_ground", "two_ray_interference", "log_distance")
FADINGS = ("nakagami", "none")


def _distances(d, name: str = "distance") -> np.ndarray:
    d = np.asarray(d, dtype=float)
    if d.size and not (np.all(np.isfinite(d)) and np.all(d >= 0)):
        bad = d[~(np.isfinite(d) & (d >= 0))].flat[0]
        raise ConfigError(f"{name} must be >= 0 and finite (m), got {bad!r}")
    return d


def _wavelength(frequency_hz: float) -> float:
    v.check("frequency_hz", frequency_hz, v.positive)
    return C / frequency_hz


def friis_loss_db(d, frequency_hz: float) -> np.ndarray:
    """Free-space path loss (dB) at ground distances ``d`` (m)."""
    lam = _wavelength(frequency_hz)
    d = _distances(d)
    return 20.0 * np.log10(4.0 * math.pi * np.maximum(d, 1e-3) / lam)


def two_ray_ground_loss_db(d, frequency_hz: float, h_t, h_r) -> np.ndarray:
    """Two-ray ground-reflection path loss (dB): Friis before the cross-over distance."""
    lam = _wavelength(frequency_hz)
    d = _distances(d)
    h_t = np.asarray(h_t, float)
    h_r = np.asarray(h_r, float)
    crossover = 4.0 * math.pi * h_t * h_r / lam
    far = 40.0 * np.log10(np.maximum(d, 1e-3)) - 20.0 * np.log10(h_t * h_r)
    return np.where(d < crossover, friis_loss_db(d, frequency_hz), far)


def two_ray_interference_loss_db(d, frequency_hz: float, h_t, h_r, eps_r: float = 1.02) -> np.ndarray:
    """Two-ray interference path loss (dB) of Sommer et al. (2012), eq. 3 to 5."""
    lam = _wavelength(frequency_hz)
    d = np.maximum(_distances(d), 1e-3)
    h_t = np.asarray(h_t, float)
    h_r = np.asarray(h_r, float)
    d_los = np.sqrt(d * d + (h_t - h_r) ** 2)
    d_ref = np.sqrt(d * d + (h_t + h_r) ** 2)
    phi = 2.0 * math.pi * (d_los - d_ref) / lam
    sin_t = (h_t + h_r) / d_ref
    cos_t = d / d_ref
    root = np.sqrt(eps_r - cos_t * cos_t)
    gamma = (sin_t - root) / (sin_t + root)
    mag2 = np.abs(1.0 + gamma * np.exp(1j * phi)) ** 2
    # Exact cancellation of the two rays would be an infinite loss; 1e-12 (120 dB) bounds it.
    return 20.0 * np.log10(4.0 * math.pi * d_los / lam) - 10.0 * np.log10(np.maximum(mag2, 1e-12))


def log_distance_loss_db(d, frequency_hz: float, exponent: float, reference_distance_m: float = 1.0) -> np.ndarray:
    """Log-distance path loss (dB): Friis at ``d0``, then ``10 n log10(d / d0)``."""
    d = _distances(d)
    d0 = reference_distance_m
    ref = friis_loss_db(np.asarray(d0), frequency_hz)
    return np.where(d <= d0, friis_loss_db(d, frequency_hz), ref + 10.0 * exponent * np.log10(np.maximum(d, d0) / d0))


def nakagami_gain(m, size, rng: np.random.Generator) -> np.ndarray:
    """Linear power gains (mean 1) of Nakagami-m fading: Gamma(m, 1/m) variates."""
    m = np.asarray(m, float)
    return rng.gamma(m, 1.0 / m, size=size)


@attrs.frozen(kw_only=True)
class PropagationParams:
    """How radio power decays with distance, and its fading.

    Attributes
    ----------
    model : str
        One of :data:`MODELS` (default ``"free_space"``: the 114 m range of the default link budget, docs/model.md).
    path_loss_exponent : float
        ``n`` of ``log_distance`` (2 is free space; 2.7 to 3.5 urban).
    reference_distance_m : float
        m, ``d0`` of ``log_distance``.
    eps_r : float
        Relative permittivity of the ground (``two_ray_interference``; 1.02 after
        Sommer et al. 2012).
    vehicle_antenna_height_m, rsu_antenna_height_m : float
        m, antenna heights (1.895 m: the roof-top antenna of Sommer's measurements).
    vehicle_antenna_gain_dbi, rsu_antenna_gain_dbi : float
        dBi, antenna gains (0: isotropic, as in the paper's link budget).
    fading : str
        ``"nakagami"`` or ``"none"``.
    nakagami_m : float
        Shape ``m`` (>= 0.5) of the Nakagami fading near the transmitter.
    nakagami_m_far : float or None
        Shape beyond ``nakagami_breakpoint_m`` (None: ``nakagami_m`` everywhere).
    nakagami_breakpoint_m : float
        m, distance where the shape switches to ``nakagami_m_far``.
    """

    model: str = attrs.field(default="free_space", validator=v.one_of(*MODELS))
    path_loss_exponent: float = attrs.field(default=2.0, validator=v.positive)
    reference_distance_m: float = attrs.field(default=1.0, validator=v.positive)  # m
    eps_r: float = attrs.field(default=1.02, validator=v.greater_than(1.0))
    vehicle_antenna_height_m: float = attrs.field(default=1.895, validator=v.positive)  # m
    rsu_antenna_height_m: float = attrs.field(default=1.895, validator=v.positive)  # m
    vehicle_antenna_gain_dbi: float = attrs.field(default=0.0, validator=v.finite)  # dBi
    rsu_antenna_gain_dbi: float = attrs.field(default=0.0, validator=v.finite)  # dBi
    fading: str = attrs.field(default="nakagami", validator=v.one_of(*FADINGS))
    nakagami_m: float = attrs.field(default=3.0)
    nakagami_m_far: float | None = attrs.field(default=None)
    nakagami_breakpoint_m: float = attrs.field(default=80.0, validator=v.positive)  # m

    @nakagami_m.validator
    def _m(self, attr, value) -> None:
        v.finite(self, attr, value)
        if value < 0.5:
            raise ConfigError(f"nakagami_m must be >= 0.5 (the Nakagami shape's lower bound), got {value!r}")

    @nakagami_m_far.validator
    def _m_far(self, attr, value) -> None:
        if value is not None:
            self._m(attr, value)


#: Ranges found by :meth:`Propagation.range_m`, by its arguments (bounded: cleared at 256).
_RANGES: dict[tuple, float] = {}


class Propagation:
    """Mean received power and fading for one carrier frequency.

    Parameters
    ----------
    params : PropagationParams
    frequency_hz : float
        Hz, carrier.
    """

    def __init__(self, params: PropagationParams | None = None, frequency_hz: float = 5.890e9) -> None:
        self.params = params if params is not None else PropagationParams()
        self.frequency_hz = float(v.check("frequency_hz", frequency_hz, v.positive))
        self.wavelength_m = C / self.frequency_hz
        p = self.params
        self._m_near = p.nakagami_m
        self._m_far = p.nakagami_m if p.nakagami_m_far is None else p.nakagami_m_far

    # -- path loss -------------------------------------------------------------
    def path_loss_db(self, d, h_t=None, h_r=None) -> np.ndarray:
        """Mean path loss (dB) at ground distance ``d`` (m) between antennas at ``h_t``, ``h_r`` (m)."""
        p = self.params
        h_t = p.vehicle_antenna_height_m if h_t is None else h_t
        h_r = p.vehicle_antenna_height_m if h_r is None else h_r
        if p.model == "free_space":
            return friis_loss_db(d, self.frequency_hz)
        if p.model == "two_ray_ground":
            return two_ray_ground_loss_db(d, self.frequency_hz, h_t, h_r)
        if p.model == "two_ray_interference":
            return two_ray_interference_loss_db(d, self.frequency_hz, h_t, h_r, p.eps_r)
        return log_distance_loss_db(d, self.frequency_hz, p.path_loss_exponent, p.reference_distance_m)

    def mean_rx_dbm(self, tx_power_dbm, d, *, tx_is_rsu=False, rx_is_rsu=False) -> np.ndarray:
        """Mean received power (dBm) at distance ``d`` (m), antenna gains and heights included.

        ``tx_is_rsu`` / ``rx_is_rsu`` (bool arrays broadcastable with ``d``) pick
        the RSU antenna's height and gain instead of the vehicle's.
        """
        tx = float(tx_power_dbm)
        if not math.isfinite(tx):
            raise ConfigError(f"tx_power_dbm must be finite, got {tx_power_dbm!r}")
        p = self.params
        h_t = np.where(tx_is_rsu, p.rsu_antenna_height_m, p.vehicle_antenna_height_m)
        h_r = np.where(rx_is_rsu, p.rsu_antenna_height_m, p.vehicle_antenna_height_m)
        g = np.where(tx_is_rsu, p.rsu_antenna_gain_dbi, p.vehicle_antenna_gain_dbi) + np.where(
            rx_is_rsu, p.rsu_antenna_gain_dbi, p.vehicle_antenna_gain_dbi
        )
        return tx + g - self.path_loss_db(d, h_t, h_r)

    # -- fading ----------------------------------------------------------------
    def nakagami_m_at(self, d) -> np.ndarray:
        """Nakagami shape at distance ``d`` (m)."""
        return np.where(np.asarray(d) < self.params.nakagami_breakpoint_m, self._m_near, self._m_far)

    def fading_gain(self, d, rng: np.random.Generator) -> np.ndarray:
        """Linear power gains (mean 1) for links of length ``d`` (m), one draw per element."""
        d = np.asarray(d, float)
        if self.params.fading == "none":
            return np.ones(d.shape)
        if self._m_near == self._m_far:
            return rng.gamma(self._m_near, 1.0 / self._m_near, size=d.shape)
        m = self.nakagami_m_at(d)
        return rng.gamma(m, 1.0 / m)

    def delivery_probability(self, tx_power_dbm, d, threshold_dbm, **kw) -> np.ndarray:
        """Probability that the faded power at distance ``d`` reaches ``threshold_dbm``.

        Closed form: ``P(G >= x) = Q(m, m x)`` with ``G ~ Gamma(m, 1/m)`` and
        ``x`` the ratio threshold / mean power (``Q`` the regularised upper
        incomplete gamma function); a step at the mean range without fading.
        """
        margin_db = np.asarray(threshold_dbm, float) - self.mean_rx_dbm(tx_power_dbm, d, **kw)
        x = 10.0 ** (margin_db / 10.0)
        if self.params.fading == "none":
            return (x <= 1.0).astype(float)
        m = self.nakagami_m_at(d)
        from scipy import special  # imported here: `import v2i` stays light

        return special.gammaincc(m, m * x)

    # -- ranges ----------------------------------------------------------------
    def range_m(self, tx_power_dbm: float, threshold_dbm: float, *, max_m: float = 20_000.0, **kw) -> float:
        """m, the largest distance at which the *mean* power still reaches ``threshold_dbm``.

        Found on a 0.05 m grid so that the non-monotonic two-ray
        interference model is handled (its last crossing counts). The grid's
        400,000 powers cost a few ms, paid at every radio's set-up: the
        ranges found are kept per parameters, threshold and antenna flags
        (a pure function of them), so a process computes each once.
        """
        v.check("threshold_dbm", threshold_dbm, v.finite)
        try:
            key = (self.params, self.frequency_hz, float(tx_power_dbm), float(threshold_dbm), float(max_m))
            key += tuple(sorted((k, bool(f)) for k, f in kw.items() if isinstance(f, (bool, np.bool_))))
            hash(key)
        except (TypeError, ValueError):  # unhashable parameters, or not numbers (refused below): no memo
            key = None
        if key is not None and len(key) == 5 + len(kw) and key in _RANGES:
            return _RANGES[key]
        d = np.arange(0.05, max_m, 0.05)
        ok = self.mean_rx_dbm(tx_power_dbm, d, **kw) >= threshold_dbm
        idx = np.flatnonzero(ok)
        got = float(d[idx[-1]]) if idx.size else 0.0
        if key is not None and len(key) == 5 + len(kw):
            if len(_RANGES) >= 256:
                _RANGES.clear()
            _RANGES[key] = got
        return got
