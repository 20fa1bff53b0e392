"""The attack models from their TOML form: ``[attack.fdi]`` / ``[[attack.fdi]]`` and ``[[attack.dos]]``.

:func:`fdi_from_toml` and :func:`dos_from_toml` read the tables of a scenario file (the inverse of
the models' ``describe()``); :func:`make_fdi` makes an FDI from anything the Python API accepts
(None, a name, an FDI, a callable, a TOML-shaped dict or a list of those).
"""
from __future__ import annotations

from rmfac._checks import brief, check_number
from rmfac.errors import ScenarioError
from rmfac.model.attacks.dos import DOS_MODELS, DosSchedule
from rmfac.model.attacks.fdi import FDI, FDI_MODELS, FDISum, FunctionFDI, PaperFDI

__all__ = []

#: the keys every ``[attack.fdi]`` entry takes besides its model's parameters
FDI_COMMON = ("model", "agents", "during", "gain")
#: the keys every ``[[attack.dos]]`` block takes besides its model's parameters
DOS_COMMON = ("model", "agents", "components")


# ============================================================================ FDI

def make_fdi(spec) -> FDI:
    """An FDI from None, "none", "paper", an :class:`FDI`, a callable, a TOML-shaped dict or a list.

    A list of callables and None only is today's per-agent
    :class:`FunctionFDI` (one callable per agent); any other list is an
    :class:`FDISum` of its items (each through ``rmfac.model.attacks.files.make_fdi``).

    >>> from rmfac.model.attacks import BiasFDI
    >>> make_fdi([BiasFDI(1.0), "paper"]).describe()
    [{'model': 'bias', 'value': 1.0}, {'model': 'paper', 'period': 1500.0}]
    """
    if spec is None or (isinstance(spec, str) and spec == "none"):
        return FDI()
    if isinstance(spec, str):
        if spec == "paper":
            return PaperFDI()
        raise ValueError(f"fdi: unknown model name {spec!r} (a name may be 'none' or 'paper'; other models take "
                         "parameters: use their classes or a TOML-shaped dict)")
    if isinstance(spec, FDI):
        return spec
    if isinstance(spec, dict):
        return fdi_from_toml(spec)
    if isinstance(spec, (list, tuple)):
        if spec and all((d is None or callable(d)) and not isinstance(d, FDI) for d in spec):
            return FunctionFDI(list(spec))
        return FDISum([make_fdi(e) for e in spec])
    if callable(spec):
        return FunctionFDI(spec)
    raise TypeError(f"fdi: expected a callable delta(k, y), None, 'none', 'paper', an FDI, a dict or a list of "
                    f"those, got {brief(spec)}")


def _fdi_entry(table, key):
    from rmfac._checks import check_tree, key_text

    if not isinstance(table, dict):
        raise ScenarioError(f"{key}: expected a table, got {brief(table)}")
    check_tree(table, key, max_depth=8)     # nesting, sizes and 64-bit integers before any parameter is read
    model = table.get("model", "none")
    if model == "callable":
        raise ScenarioError(f"{key}.model = 'callable': a callable FDI comes only through the Python API "
                            "(rmfac.model.attacks.FunctionFDI); input files never carry code")
    if not isinstance(model, str) or model not in FDI_MODELS:
        raise ScenarioError(f"{key}.model = {brief(model)}: expected one of {list(FDI_MODELS)}")
    cls = FDI_MODELS[model]
    allowed = set(FDI_COMMON) | set(cls.params) | ({"period"} if model == "none" else set())
    unknown = sorted(set(table) - allowed, key=str)
    if unknown:
        raise ScenarioError(f"{key}.{key_text(unknown[0])}: unknown key for model {model!r} (expected one of "
                            f"{sorted(allowed)})")
    for p in cls.required:
        if p not in table:
            raise ScenarioError(f"{key}.{p}: required key is missing (model {model!r})")
    if model == "none" and "period" in table:     # today's files: [attack.fdi] model = "none", period = ...
        check_number(table["period"], f"{key}.period", 0, lo_open=True, what="a number")
    kw = {p: table[p] for p in cls.params if p in table}
    common = {p: table[p] for p in ("agents", "during", "gain") if p in table}
    return cls(**kw, **common, key=key)


def fdi_from_toml(value, key="attack.fdi") -> FDI:
    """The FDI of an ``[attack.fdi]`` table or of ``[[attack.fdi]]`` entries (which add up).

    Keys of an entry: ``model`` (default "none"; one of :data:`FDI_MODELS`),
    ``agents``, ``during``, ``gain`` and the model's parameters (``paper``:
    ``period`` (default 1500), ``phase`` (default 0); ``bias``: ``value``;
    ``ramp``: ``slope``; ``sine``: ``amplitude``, ``period``, ``phase``;
    ``noise``: ``distribution``, ``bound``, ``std``, ``seed``; ``scaling``:
    ``factor``; ``replay``: ``record``). A list gives an :class:`FDISum`
    whose entries' keys are ``attack.fdi[j]``.

    >>> f = fdi_from_toml([{"model": "bias", "value": [0.3, -0.2], "agents": [1, 2], "during": [[200, 600]]}])
    >>> f.entries
    [BiasFDI(agents=[1, 2], during=[[200, 600]], gain=1.0, value=[0.3, -0.2])]
    >>> fdi_from_toml(f.describe()) == f
    True
    """
    if isinstance(value, dict):
        return _fdi_entry(value, key)
    if isinstance(value, list):
        return FDISum([_fdi_entry(t, f"{key}[{j}]") for j, t in enumerate(value)], key=key)
    raise ScenarioError(f"{key}: expected a table ([{key}]) or an array of tables ([[{key}]]), got {brief(value)}")


# ============================================================================ DoS

def dos_from_toml(value, key="attack.dos") -> DosSchedule:
    """The :class:`DosSchedule` of ``[[attack.dos]]`` blocks (a list of tables).

    ``model`` is optional (default "intervals"; one of :data:`DOS_MODELS`);
    every block takes ``agents`` and ``components`` ("all" or index lists);
    the blocks' keys are ``attack.dos[j]``.

    >>> s = dos_from_toml([{"model": "periodic", "period": 100, "on": 20, "offset": 10},
    ...                    {"intervals": [[0, 5]], "agents": [0]}])
    >>> s.describe()[0]
    {'model': 'periodic', 'period': 100, 'on': 20, 'offset': 10, 'agents': 'all', 'components': 'all'}
    """
    from rmfac._checks import check_tree, key_text

    if not isinstance(value, list):
        raise ScenarioError(f"{key}: expected an array of tables ([[{key}]] blocks), got {brief(value)}")
    blocks = []
    for j, t in enumerate(value):
        bk = f"{key}[{j}]"
        if not isinstance(t, dict):
            raise ScenarioError(f"{bk}: expected a table, got {brief(t)}")
        check_tree(t, bk, max_depth=8)      # nesting, sizes and 64-bit integers before any parameter is read
        model = t.get("model", "intervals")
        if not isinstance(model, str) or model not in DOS_MODELS:
            raise ScenarioError(f"{bk}.model = {brief(model)}: expected one of {list(DOS_MODELS)}")
        cls = DOS_MODELS[model]
        allowed = set(DOS_COMMON) | set(cls.params)
        unknown = sorted(set(t) - allowed, key=str)
        if unknown:
            raise ScenarioError(f"{bk}.{key_text(unknown[0])}: unknown key in [{key}] for model {model!r} "
                                f"(expected one of {sorted(allowed)})")
        for p in cls.required:
            if p not in t:
                raise ScenarioError(f"{bk}.{p}: required key is missing (model {model!r})")
        kw = {p: t[p] for p in cls.params if p in t}
        kw.update({p: t[p] for p in ("agents", "components") if p in t})
        blocks.append(cls(**kw, key=bk))
    return DosSchedule(blocks)
