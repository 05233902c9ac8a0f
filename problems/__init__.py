"""The cycling problems and their studies: work loops (Martin & Nichols 2018), the isokinetic
sprint (van Soest & Casius 2000), the two-leg start-up (Raasch et al. 1997)."""
import ocp  # noqa: F401  (first: its BLAS thread setting must precede numpy's import)
