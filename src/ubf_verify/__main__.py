"""``python -m ubf_verify``: the same command line as ``ubf-verify``."""

from .cli import main

main()
