"""A module's kernels as plain Python: what ``NUMBA_DISABLE_JIT=1`` runs (and mutmut and coverage see).

``load_without_jit("rfpid_sim.wind")`` executes the module's source again, under another name, with
numba's jit switched off while its decorators run, so every ``@njit`` function in it is the plain
Python function; the imported module itself stays compiled.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

import numba


def load_without_jit(module_name: str) -> ModuleType:
    spec = importlib.util.find_spec(module_name)
    plain_name = f"_plain_{module_name.replace('.', '_')}"
    plain = importlib.util.spec_from_file_location(plain_name, spec.origin)
    module = importlib.util.module_from_spec(plain)
    before = numba.config.DISABLE_JIT
    numba.config.DISABLE_JIT = True
    sys.modules[plain_name] = module        # dataclasses look their module up while they are built
    try:
        plain.loader.exec_module(module)
    finally:
        numba.config.DISABLE_JIT = before
    return module
