"""Figures and written reports built from trajectories and metrics (never re-simulating)."""
