"""The ESC bus over DroneCAN: adapter, wire codec, estimator, listener, injector.

- :mod:`mavaug.can.adapter`   interface strings and the dronecan driver that fixes the two
  dronecan 1.0.27 / python-can 4.6 clashes
- :mod:`mavaug.can.wire`      frames <-> DroneCAN transfers, every rejected frame counted (pure)
- :mod:`mavaug.can.estimator` per-motor d_hat from speed against command (pure)
- :mod:`mavaug.can.listener`  the companion's listener: ``poll(now_s)``, ``status()``
- :mod:`mavaug.can.inject`    ``set_esc_d(iface, motor, d_pct, timeout_s)``
"""

from mavaug.can.adapter import CanIfaceError, IfaceSpec, PythonCanDriver, make_node, parse_iface
from mavaug.can.estimator import EstimatorParams, EstimatorSnapshot, ThrustLossEstimator
from mavaug.can.inject import EscParamError, get_esc_d, set_esc_d
from mavaug.can.listener import EscBusListener, EscBusMonitor

__all__ = ["CanIfaceError", "IfaceSpec", "PythonCanDriver", "make_node", "parse_iface",
           "EstimatorParams", "EstimatorSnapshot", "ThrustLossEstimator", "EscParamError",
           "get_esc_d", "set_esc_d", "EscBusListener", "EscBusMonitor"]
