#!/usr/bin/env python3
"""Print a ROS_DOMAIN_ID in 1..101 that no DDS participant on this machine seems to use.

Fast DDS binds UDP port 7400 + 250 * id (discovery multicast) and 7410 + 250 * id (the first
participant's discovery unicast) for domain ``id``. A domain whose ports can both be bound
here is taken as free. The order is random, so concurrent runs rarely pick the same domain.
Used by scripts/test.sh, .ci/run and test/conftest.py.
"""

from __future__ import annotations

import random
import socket

FIRST_DOMAIN = 1
LAST_DOMAIN = 101


def port_free(port: int) -> bool:
    """Return True if UDP ``port`` on 127.0.0.1 can be bound right now."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError:
        return False
    finally:
        sock.close()
    return True


def pick_domain_id(rng: random.Random | None = None) -> int:
    """Return a random domain id in 1..101 whose Fast DDS discovery ports are free."""
    rng = rng or random.SystemRandom()
    candidates = list(range(FIRST_DOMAIN, LAST_DOMAIN + 1))
    rng.shuffle(candidates)
    for domain in candidates:
        if port_free(7400 + 250 * domain) and port_free(7410 + 250 * domain):
            return domain
    return candidates[0]


if __name__ == "__main__":
    print(pick_domain_id())
