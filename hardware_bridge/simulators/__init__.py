"""Device simulators that move the simulated rig, for tests and ``--simulate-device``.

- :class:`MotionCardSimulator`: the serial motion card behind a pseudo-terminal.
- :class:`DrivePairSimulator`: two CiA 402 drives (canopen LocalNodes) on a python-can bus.
"""

from hardware_bridge.simulators.cia402 import DrivePairSimulator, SimulatedDrive
from hardware_bridge.simulators.motion_card import MotionCardSimulator

__all__ = ["DrivePairSimulator", "MotionCardSimulator", "SimulatedDrive"]
