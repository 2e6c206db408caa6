"""ubf-verify: check, reproduce and compare barrier-Lyapunov controllers for marine vessels."""

__version__ = "0.1.0"
