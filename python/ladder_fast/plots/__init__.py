"""Figures shared by the commands: the helpers every plot uses (`figure`) and the measured vs
simulated channel figures (`channels`). A study's own figure lives beside the study."""
