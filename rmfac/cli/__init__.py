"""The ``rmfac`` command (:mod:`rmfac.cli.commands`), its console entry point, its worker pools and
the ``rmfac reproduce`` job. The top layer of :mod:`rmfac`; :mod:`rmfac.analysis` adds its commands
through the ``rmfac.commands`` entry point.
"""
from rmfac._api import lazy_api

API = {}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
