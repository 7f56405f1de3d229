"""The CyberGear motor's ranges (manual 4.1.2 / 4.1.3) and the timing they imply, for the codec and deploy's checks.

Kept apart from the CAN codec (``cybergear.py``) so that checking a trajectory does not load python-can.
"""

from __future__ import annotations

import math

P_MIN, P_MAX = -4.0 * math.pi, 4.0 * math.pi  # rad
V_MIN, V_MAX = -30.0, 30.0  # rad/s
KP_MIN, KP_MAX = 0.0, 500.0  # N m / rad
KD_MIN, KD_MAX = 0.0, 5.0  # N m s / rad
T_MIN, T_MAX = -12.0, 12.0  # N m

#: CAN timeout the controller programs (CyberGearBus default): a motor without a command for this long stops.
DEFAULT_CAN_TIMEOUT_S = 0.1
