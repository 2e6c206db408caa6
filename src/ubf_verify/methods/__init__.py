"""Controllers as definitions: a barrier ``V`` in one expression and the choices of the law.

- :mod:`~ubf_verify.methods.definition`: parse ``V(E, k)`` and derive every term symbolically;
- :mod:`~ubf_verify.methods.files`: method files (TOML), read and written from one schema;
- :mod:`~ubf_verify.methods.barrier`: a definition with its generated kernels, and the
  built-in barriers by name;
- :mod:`~ubf_verify.methods.registry`: the built-in methods and user files by id.
"""
