"""core.estimation."""
