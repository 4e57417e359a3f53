"""IEEE 802.11p PHY and MAC timing: airtimes, frame sizes, EDCA, SINR thresholds.

802.11p is the 10 MHz, half-clocked OFDM PHY of IEEE Std 802.11-2012 clause
18 (formerly 802.11a) operated outside the context of a BSS (OCB), with the
channel access of IEEE 1609.4. Timing (802.11-2012 Table 18-17, 10 MHz
column): preamble 32 us, SIGNAL 8 us, OFDM symbol 8 us, slot 13 us, SIFS
32 us; PPDU = preamble + SIGNAL + ceil((16 service + 8 L + 6 tail) / N_DBPS)
symbols (eq. 18-29).

EDCA parameters for OCB (802.11-2012 Table 8-106, also IEEE 1609.4 and ETSI
EN 302 663), with aCWmin = 15, aCWmax = 1023:

=======  =====  =====  =====
AC       AIFSN  CWmin  CWmax
=======  =====  =====  =====
AC_BK    9      15     1023
AC_BE    6      15     1023
AC_VI    3      7      15
AC_VO    2      3      7
=======  =====  =====  =====

``AIFS[AC] = SIFS + AIFSN[AC] * slot``.

Minimum SINR per rate
---------------------
The receiver minimum input sensitivity of 802.11-2012 Table 18-14 (10 MHz
channel) is -85, -84, -82, -80, -77, -73, -69, -68 dBm for 3, 4.5, 6, 9, 12,
18, 24, 27 Mbit/s (10 % PER, 1000-byte PSDU). Clause 18.3.10.2 derives it
from a noise figure of 10 dB and an implementation margin of 5 dB, i.e. a
noise-plus-margin floor of ``-174 + 10 log10(10 MHz) + 10 + 5 = -89`` dBm; the
SINR a frame needs at each rate is thus the sensitivity minus -89 dBm:
4, 5, 7, 9, 12, 16, 20, 21 dB (:data:`MIN_SINR_DB`).
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .. import validate as v
from ..errors import ConfigError

SLOT_S = 13e-6  # s, aSlotTime (10 MHz)
SIFS_S = 32e-6  # s, aSIFSTime (10 MHz)
PREAMBLE_S = 32e-6  # s, PLCP preamble (10 MHz)
SIGNAL_S = 8e-6  # s, SIGNAL field, one symbol
SYMBOL_S = 8e-6  # s, OFDM symbol incl. guard interval (10 MHz)
SERVICE_BITS = 16
TAIL_BITS = 6

#: bit/s -> data bits per OFDM symbol (N_DBPS, 802.11-2012 Table 18-4, 10 MHz rates).
N_DBPS = {3e6: 24, 4.5e6: 36, 6e6: 48, 9e6: 72, 12e6: 96, 18e6: 144, 24e6: 192, 27e6: 216}
RATES_BPS = tuple(sorted(N_DBPS))
#: dBm, receiver minimum input sensitivity per rate (802.11-2012 Table 18-14, 10 MHz).
MIN_SENSITIVITY_DBM = {
    3e6: -85.0,
    4.5e6: -84.0,
    6e6: -82.0,
    9e6: -80.0,
    12e6: -77.0,
    18e6: -73.0,
    24e6: -69.0,
    27e6: -68.0,
}
#: dB, SINR needed per rate: sensitivity minus the -89 dBm noise + NF + margin floor (clause 18.3.10.2).
MIN_SINR_DB = {r: s + 89.0 for r, s in MIN_SENSITIVITY_DBM.items()}

# Frame sizes in bytes.
MAC_HEADER_B = 24  # QoS-less data header of OCB frames (Frame Control .. Sequence Control)
FCS_B = 4
LLC_SNAP_B = 8
IPV4_B = 20
UDP_B = 8
TCP_B = 20
ACK_FRAME_B = 14  # MAC ACK: Frame Control, Duration, RA, FCS
MTU_B = 1500  # IP MTU over 802.11 (LLC/SNAP encapsulation of Ethernet-sized datagrams)
MAX_PAYLOAD_B = {"udp": MTU_B - IPV4_B - UDP_B, "tcp": MTU_B - IPV4_B - TCP_B}
OVERHEAD_B = {
    "udp": MAC_HEADER_B + FCS_B + LLC_SNAP_B + IPV4_B + UDP_B,
    "tcp": MAC_HEADER_B + FCS_B + LLC_SNAP_B + IPV4_B + TCP_B,
}

#: AC -> (AIFSN, CWmin, CWmax) for OCB (802.11-2012 Table 8-106).
EDCA = {"AC_BK": (9, 15, 1023), "AC_BE": (6, 15, 1023), "AC_VI": (3, 7, 15), "AC_VO": (2, 3, 7)}
ACCESS_CATEGORIES = tuple(EDCA)


def check_rate(rate_bps: float, name: str = "rate") -> float:
    """The rate if it is an 802.11p 10 MHz rate, else a ConfigError listing them."""
    try:
        r = float(rate_bps)
    except (TypeError, ValueError):
        r = math.nan
    for known in RATES_BPS:
        if abs(r - known) < 1.0:
            return known
    raise ConfigError(
        f"{name} must be an 802.11p rate ({', '.join(f'{x / 1e6:g}' for x in RATES_BPS)} Mbit/s), got {rate_bps!r}"
    )


def check_ac(ac: str) -> str:
    """The EDCA access category ``ac`` if it is one of :data:`EDCA`'s, else a ConfigError listing them."""
    if ac not in EDCA:
        raise ConfigError(f"access category must be one of {', '.join(EDCA)}, got {ac!r}")
    return ac


def airtime_s(psdu_bytes, rate_bps: float) -> np.ndarray:
    """s, duration of a PPDU carrying ``psdu_bytes`` (MAC frame incl. FCS) at ``rate_bps``."""
    n = N_DBPS[check_rate(rate_bps)]
    b = np.asarray(psdu_bytes)
    symbols = np.ceil((SERVICE_BITS + 8 * b + TAIL_BITS) / n)
    return PREAMBLE_S + SIGNAL_S + SYMBOL_S * symbols


def frame_bytes(payload_bytes, transport: str) -> np.ndarray:
    """B, MAC frame (PSDU) carrying an application payload over ``"udp"`` or ``"tcp"``.

    Raises ConfigError if a payload is negative or exceeds what one IP
    datagram of the MTU carries (no fragmentation is modelled).
    """
    if transport not in OVERHEAD_B:
        raise ConfigError(f"transport must be 'udp' or 'tcp', got {transport!r}")
    p = np.asarray(payload_bytes)
    if p.size and (np.any(p < 0) or np.any(p > MAX_PAYLOAD_B[transport])):
        bad = p[(p < 0) | (p > MAX_PAYLOAD_B[transport])].flat[0]
        raise ConfigError(
            f"payload must be within [0, {MAX_PAYLOAD_B[transport]}] B over {transport} (MTU {MTU_B} B), got {bad!r}"
        )
    return p + OVERHEAD_B[transport]


def data_airtime_s(payload_bytes, transport: str, rate_bps: float) -> np.ndarray:
    """s, airtime of a data frame carrying ``payload_bytes`` of application data."""
    return airtime_s(frame_bytes(payload_bytes, transport), rate_bps)


def ack_airtime_s(basic_rate_bps: float) -> float:
    """s, airtime of a MAC ACK at the basic rate (64 us at 6 Mbit/s)."""
    return float(airtime_s(ACK_FRAME_B, basic_rate_bps))


def aifs_s(ac: str) -> float:
    """s, ``SIFS + AIFSN * slot`` of access category ``ac``."""
    return SIFS_S + EDCA[check_ac(ac)][0] * SLOT_S


def noise_floor_dbm(sensitivity_dbm: float, rate_bps: float) -> float:
    """dBm, noise floor that makes ``sensitivity_dbm`` the threshold of ``rate_bps``.

    A receiver whose sensitivity at a rate is ``S`` has, by definition, noise
    and implementation losses ``S - MIN_SINR_DB[rate]`` (the default -89 dBm
    at 27 Mbit/s: -110 dBm).
    """
    return float(sensitivity_dbm) - MIN_SINR_DB[check_rate(rate_bps)]


@attrs.frozen(kw_only=True)
class MacParams:
    """802.11p MAC/PHY settings of the radio models (beyond :class:`~v2i.params.V2IParams`).

    Attributes
    ----------
    access_category : str
        EDCA AC of application traffic (``AC_BE``: IP traffic, IEEE 1609.3).
    basic_rate_bps : float
        bit/s, rate of MAC ACKs (and broadcast control frames): 6 Mbit/s, the
        mandatory rate of ETSI ITS-G5 and the usual 802.11p default.
    retry_limit : int
        Transmission attempts of a unicast frame before it is dropped
        (dot11ShortRetryLimit, 7).
    cs_threshold_dbm : float or None
        dBm, carrier-sense (CCA) threshold: the medium is busy while the
        summed power of ongoing frames reaches it (None: the sensitivity, so
        every decodable frame defers the others).
    noise_floor_dbm : float or None
        dBm, thermal noise plus receiver losses (None: from the sensitivity and
        the data rate, :func:`noise_floor_dbm`).
    queue_limit : int
        Frames per access-category queue; a frame that does not fit is dropped.
    fade_margin_db : float
        dB (event-level model). A frame is received and sensed, with its
        fading drawn, only at nodes where its mean power reaches the lower of
        the sensitivity and the carrier-sense threshold minus this margin
        (the *near set*; free space at 0 dBm: 360 m). Beyond it a Nakagami
        gain (m >= 1) would have to exceed 10 dB to matter: probability below
        5e-5; and a frame there adds less than a tenth of the carrier-sense
        threshold.
    interference_margin_db : float
        dB (event-level model), the interference cutoff: beyond the near set, a
        frame still interferes with receptions, at its mean power, wherever
        that reaches the noise floor minus this margin (10 dB: a tenth of the
        noise, 0.4 dB of SINR; free space at 0 dBm: 4 km); below it, it is
        neglected. ``inf`` keeps every interferer.
    """

    access_category: str = attrs.field(default="AC_BE", validator=v.one_of(*EDCA))
    basic_rate_bps: float = attrs.field(default=6e6)
    retry_limit: int = attrs.field(default=7, validator=v.positive_int)
    cs_threshold_dbm: float | None = attrs.field(default=None)
    noise_floor_dbm: float | None = attrs.field(default=None)
    queue_limit: int = attrs.field(default=64, validator=v.positive_int)
    fade_margin_db: float = attrs.field(default=10.0)  # dB
    interference_margin_db: float = attrs.field(default=10.0)  # dB

    @fade_margin_db.validator
    def _fade_margin(self, attr, value) -> None:
        v.finite(self, attr, value)
        if value < 0:
            raise ConfigError(f"{attr.name} must be >= 0 (dB), got {value!r}")

    @interference_margin_db.validator
    def _interference_margin(self, attr, value) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value) or value < 0:
            raise ConfigError(f"{attr.name} must be >= 0 (dB; inf keeps every interferer), got {value!r}")

    @basic_rate_bps.validator
    def _rate(self, attr, value) -> None:
        check_rate(value, attr.name)

    @cs_threshold_dbm.validator
    @noise_floor_dbm.validator
    def _opt_dbm(self, attr, value) -> None:
        if value is not None:
            v.finite(self, attr, value)


def check_radio(params) -> None:
    """ConfigError unless the radio fields of ``params`` (V2IParams) are usable by the 802.11p models."""
    check_rate(params.data_rate_bps, "data_rate_bps")
    if abs(params.bandwidth_hz - 10e6) > 1.0:
        raise ConfigError(f"bandwidth_hz must be 10e6 for 802.11p (10 MHz OFDM timing), got {params.bandwidth_hz!r}")
    for name in ("tx_power_dbm", "sensitivity_dbm"):
        val = getattr(params, name)
        if not math.isfinite(val):
            raise ConfigError(f"{name} must be finite, got {val!r}")
    if params.payload_bytes > MAX_PAYLOAD_B["tcp"]:
        raise ConfigError(
            f"payload_bytes must be at most {MAX_PAYLOAD_B['tcp']} B (MTU {MTU_B} B over TCP), got {params.payload_bytes!r}"
        )
