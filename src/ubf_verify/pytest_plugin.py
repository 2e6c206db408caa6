"""pytest plugin (entry point ``pytest11``): the hypothesis profiles of :mod:`ubf_verify.testing`.

Registering at import time, when pytest loads its plugins, makes the profiles known before
hypothesis reads ``--hypothesis-profile``, so ``pytest --hypothesis-profile=ubf-thorough`` works
in any project with ubf-verify installed. No profile is loaded unless asked for.
"""

from __future__ import annotations

from .testing import register_profiles

register_profiles()
