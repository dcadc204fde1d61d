"""Validation references of the FMU: independent integrators, the full-order transient, the lumped test strings and a thin fmpy wrapper for tests."""
