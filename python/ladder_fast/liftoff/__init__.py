"""Lift-off: critical loads along a ladder-length ramp and the measured critical moment
(`liftoff`), and the Monte Carlo robustness study of the critical length (`montecarlo`)."""
