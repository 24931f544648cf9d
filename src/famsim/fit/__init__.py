"""Identification of scene keys from recordings: keys, rollouts and residuals, the solver."""
