"""Test-session settings that must precede any import of numpy (see ocp/__init__.py)."""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
