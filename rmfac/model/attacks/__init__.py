"""Attack models: false data injection (FDI) on measurements and DoS schedules.

The attacked measurement of agent i is ``yt_i(k) = y_i(k) + delta_i(k)``, delta computed from the
true outputs; a DoS schedule gives the flags h_i(k) (1 received, 0 jammed) of every channel (agent,
component). The package's modules, each owning one part:

- :mod:`rmfac.model.attacks.fdi`: the FDI base class :class:`~rmfac.FDI` and the FDI models
  (``none``, ``paper``, ``bias``, ``ramp``, ``sine``, ``noise``, ``scaling``, ``replay``, callables
  and sums), with :class:`~rmfac.TimeTableFDI`, the base of the models whose delta depends on the
  step and the agent only;
- :mod:`rmfac.model.attacks.program`: the compiled side, the paper's signal in numba and an FDI
  model compiled to an :class:`FdiProgram` for :func:`fdi_program_delta`;
- :mod:`rmfac.model.attacks.dos`: the DoS blocks, :class:`~rmfac.DosSchedule` and
  :func:`~rmfac.random_dos`;
- :mod:`rmfac.model.attacks.files`: the models from their TOML tables (``fdi_from_toml``,
  ``dos_from_toml``) and from anything the Python API accepts (``make_fdi``).

The names below are imported on first use (numba is loaded only by the names that need it); the
TOML builders of :mod:`~rmfac.model.attacks.files` and the compiled program of
:mod:`~rmfac.model.attacks.program` are imported from their modules.

Examples
--------
>>> import numpy as np
>>> from rmfac.model.attacks import BiasFDI, DosBlock, DosSchedule
>>> from rmfac.model.attacks.files import fdi_from_toml
>>> DosSchedule([DosBlock([[1, 3]], agents=[0])]).flags(steps=4, n_agents=1, n=1)[:, 0, 0]
array([1., 0., 0., 1.])
>>> fdi_from_toml({"model": "bias", "value": 0.5, "agents": [1]})(0, np.zeros((2, 1)))
array([[0. ],
       [0.5]])
"""
from rmfac._api import lazy_api

API = {
    "dos": "DosBlock PeriodicDos RandomDos MarkovDos DosSchedule random_dos",
    "fdi": "FDI PaperFDI TimeTableFDI BiasFDI RampFDI SineFDI NoiseFDI ScalingFDI ReplayFDI FunctionFDI FDISum",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
