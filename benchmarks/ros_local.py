"""DDS kept on this machine for the benchmarks that start ROS 2 participants."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def keep_dds_local() -> str:
    """Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in this process's environment (and so
    its children's) and, without a ``ROS_DOMAIN_ID``, a free one
    (scripts/pick_ros_domain.py); returns the domain id."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if "ROS_DOMAIN_ID" not in os.environ:
        picked = subprocess.run([sys.executable, str(REPO / "scripts" / "pick_ros_domain.py")],
                                capture_output=True, text=True, check=True)
        os.environ["ROS_DOMAIN_ID"] = picked.stdout.strip()
    return os.environ["ROS_DOMAIN_ID"]
