"""Dynamics about a pose: the ladder's bending mode (`ladder_mode`), the impulse test
(`impulse`), modal analysis (`modes`), state-space models for controllers (`linear_models`)
and their gain-scheduling grid (`gain_schedule`)."""
