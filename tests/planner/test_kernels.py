"""The compiled kernels' common contract: every kernel Python calls releases the GIL (``auto`` runs its members
in threads; a kernel holding the GIL would stall the others' Python work)."""

from __future__ import annotations

import importlib
import pkgutil

import planner


def _kernels():
    from numba.core.registry import CPUDispatcher

    for m in pkgutil.iter_modules(planner.__path__, "planner."):
        if not (m.name.rsplit(".", 1)[1].startswith("_") and m.name.endswith("_core")):
            continue
        mod = importlib.import_module(m.name)
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == m.name:
                yield f"{m.name}.{name}", obj


def test_every_compiled_kernel_releases_the_gil():
    kernels = dict(_kernels())
    assert len(kernels) > 50  # all the cores were found
    holding = [
        n for n, k in kernels.items() if k.targetoptions.get("inline") != "always" and not k.targetoptions.get("nogil")
    ]
    assert holding == []
