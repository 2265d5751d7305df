"""Analyses over the core: library functions returning rows and figure data (no printing, no matplotlib)."""
