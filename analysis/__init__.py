"""Formal analysis of rmfac runs (contraction checks, gain regions, certificates).

This package is built by the analysis issue; it imports :mod:`rmfac`, never the reverse.
"""
