"""The plot layer: the figures of a run (:mod:`rmfac.plot.figures`).

The figures read a run's arrays through the attributes every result has (``y``, ``u``, ``xi``, ...)
and never import the result class, so :mod:`rmfac.sim` can draw itself with them. Imports only the
base and model layers.
"""
from rmfac._api import lazy_api

API = {}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
