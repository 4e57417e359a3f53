"""TCP settings and the RFC 6298 retransmission-timer arithmetic shared by the radio models.

Both 802.11p models run a TCP with a three-way handshake, one segment per
application message (``TCP_NODELAY``: V2I messages are small and timely),
cumulative ACKs (one per segment: a report every 0.5 s leaves nothing to
delay), in-order delivery to the application, a retransmission timeout per
RFC 6298 (SRTT/RTTVAR with alpha = 1/8, beta = 1/4, K = 4, Karn's rule, a
minimum RTO, exponential backoff) and a FIN on close.
"""

from __future__ import annotations

import attrs
import numpy as np

from .. import validate as v
from ..errors import ConfigError

ALPHA = 1.0 / 8.0  # RFC 6298 (2.3)
BETA = 1.0 / 4.0
K = 4.0


@attrs.frozen(kw_only=True)
class TcpParams:
    """TCP timers and limits.

    Attributes
    ----------
    min_rto_s : float
        s, lower bound of the RTO (RFC 6298 (2.4): 1 s; Linux uses 0.2 s).
    initial_rto_s : float
        s, RTO before the first RTT sample, also of the SYN (RFC 6298 (2.1): 1 s).
    max_rto_s : float
        s, upper bound of the backed-off RTO (RFC 6298 (2.5): at least 60 s).
    syn_retries : int
        SYN retransmissions before the handshake fails (Linux ``tcp_syn_retries``, 6).
    max_retransmissions : int
        Retransmissions of a segment before the connection is declared broken
        (8: with a 1 s minimum RTO and backoff, 255 s, above the 100 s of RFC 1122's R2).
    """

    min_rto_s: float = attrs.field(default=1.0, validator=v.positive)  # s
    initial_rto_s: float = attrs.field(default=1.0, validator=v.positive)  # s
    max_rto_s: float = attrs.field(default=60.0, validator=v.positive)  # s
    syn_retries: int = attrs.field(default=6, validator=v.non_negative_int)
    max_retransmissions: int = attrs.field(default=8, validator=v.non_negative_int)

    def __attrs_post_init__(self) -> None:
        if self.min_rto_s > self.max_rto_s:
            raise ConfigError(f"min_rto_s ({self.min_rto_s} s) must not exceed max_rto_s ({self.max_rto_s} s)")


def rtt_update(srtt: np.ndarray, rttvar: np.ndarray, sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RFC 6298 (2.2)/(2.3): new ``(SRTT, RTTVAR)``; ``srtt`` nan means no sample yet."""
    first = np.isnan(srtt)
    new_var = np.where(first, sample / 2.0, (1 - BETA) * rttvar + BETA * np.abs(srtt - sample))
    new_srtt = np.where(first, sample, (1 - ALPHA) * srtt + ALPHA * sample)
    return new_srtt, new_var


def rto(srtt: np.ndarray, rttvar: np.ndarray, params: TcpParams) -> np.ndarray:
    """RFC 6298 (2.2)-(2.5): ``RTO = SRTT + max(G, K RTTVAR)`` bounded by the min and max RTO."""
    raw = np.where(np.isnan(srtt), params.initial_rto_s, srtt + np.maximum(1e-3, K * rttvar))
    return np.clip(raw, params.min_rto_s, params.max_rto_s)


def backed_off(rto_s: np.ndarray, tries: np.ndarray, params: TcpParams) -> np.ndarray:
    """RFC 6298 (5.5): the RTO doubled per retransmission, capped at ``max_rto_s``."""
    return np.minimum(rto_s * 2.0 ** np.asarray(tries), params.max_rto_s)
