"""Test-session settings that must precede any import of numpy (see ocp/__init__.py), and the
grouping that lets ``make test`` run on every core (pytest-xdist, ``--dist loadgroup``)."""
import os

import pytest

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Tests that share a module-scoped fixture (a cold sprint solve, the start-up, the 38-muscle
    study: 1-2 min each) run on one worker, so that it is computed once; the others go wherever a
    worker is free.  (A file per worker put the sprint tests, 690 of 1260 s, on one.)"""
    for item in items:
        defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
        if any(d and d[-1].scope == "module" for d in defs.values()):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
