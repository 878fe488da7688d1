"""Study methods: one module each, and the registry the pipeline dispatches on.

A method is a :class:`Method` in a module of this package: what its ``[<name>]``
section accepts, which of its settings change the model runs, the other
sections it owns, and the verbs the pipeline calls (``parse`` after the common
checks, ``run`` to compute and write its tables, ``report`` and ``findings``
for the report).  Adding a method is one new module that defines ``METHOD``
and its name in the :data:`REGISTRY` line below; nothing else in
:mod:`spart_uq.studies` branches on the method's name.

Modules here import no heavy package at import time: the study file's parser
(:mod:`..config`) reads :data:`REGISTRY`, and ``spart-uq check`` should start fast.
The shared parts of chunked methods (running a variant through the worker
pool, the summary, status and band tables) are in :mod:`._common`.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Method:
    """One study method.

    Attributes
    ----------
    name : str -- the value of ``[study] method``.
    defaults : dict -- keys of its ``[<name>]`` section with their defaults; the type of
        each default is the type a file must give (bool, int, float or str).
    run : callable -- ``run(study, result, opts)``: computes, writes its files into
        ``result.out_dir`` and fills ``result.tables``, ``timings`` and ``runs``.
        ``opts`` holds jobs, backend, scheduler, fresh and progress.
    design_keys : tuple -- the settings that change the model runs (they enter
        :meth:`~..config.Study.fingerprint`; the others are analysis settings).
    sections : tuple -- other top-level sections of the study file it owns.
    choices : dict -- allowed values of each str setting.
    ranges : dict -- (low, high) of a number setting: open for floats (default (0, 1)),
        ``low`` inclusive for ints (default (1, None)); None is unbounded.
    parse : callable, optional -- ``parse(raw, study) -> settings``: checks and values
        beyond the typed defaults, given the whole TOML table and the study built so
        far (``study.settings`` holds the typed values); raise ValueError or
        TypeError naming ``section.key``, and the parser adds the file's name.
    probe : callable, optional -- ``probe(study)``: the trial run of ``spart-uq check``;
        by default chunked methods run a few rows of each scenario and variant.
    report : callable, optional -- ``report(result) -> list[Section]``.
    findings : callable, optional -- ``findings(result) -> list[str]``: plain sentences.
    chunked : bool -- whether it runs through the worker pool (``--jobs``, ``--backend``).
    extra_inputs : callable, optional -- ``extra_inputs(outputs) -> names``: ``[inputs.*]``
        it accepts beyond the model's (calibration's ``sigma_<output>``).
    """

    name: str
    defaults: dict
    run: Callable
    design_keys: tuple = ()
    sections: tuple = ()
    choices: dict = field(default_factory=dict)
    ranges: dict = field(default_factory=dict)
    parse: Callable | None = None
    probe: Callable | None = None
    report: Callable | None = None
    findings: Callable | None = None
    chunked: bool = True
    extra_inputs: Callable | None = None


@dataclass
class Section:
    """A section of the report: markdown text, figures and tables, in that order.

    ``figures`` are (file name in the output folder, caption) pairs; ``tables``
    are (caption, DataFrame) pairs.
    """

    title: str
    text: str = ""
    figures: list = field(default_factory=list)
    tables: list = field(default_factory=list)


from . import (calibration, design, montecarlo, morris, reliability, shapley,  # noqa: E402
               sobol, table1)  # (they import Method)

REGISTRY = {m.name: m for m in (table1.METHOD, sobol.METHOD, morris.METHOD, montecarlo.METHOD,
                                reliability.METHOD, design.METHOD, calibration.METHOD,
                                shapley.METHOD)}


def get(name):
    """The registered :class:`Method` called ``name``; KeyError if there is none."""
    return REGISTRY[name]
