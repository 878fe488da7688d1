"""Turning design rows into model runs: the picklable chunk task of a study."""
from __future__ import annotations

import functools
import json
from dataclasses import dataclass, replace

import numpy as np

from .. import model
from ..numerics.mission import STATUS
from ..numerics.simulate import simulate_arrays
from ..probability.gain import GAS_INPUTS, STATUS_COLUMNS, as_frame, spin_gain_arrays
from ..probability.sampling import random_rows


@dataclass(frozen=True)
class Evaluator:
    """Everything a worker needs to compute rows of one study variant.

    ``design`` is the (n_design, d) unit design, or None for plain Monte Carlo,
    whose rows are drawn on demand (:func:`~spart_uq.probability.sampling.random_rows`;
    they are not stored as ``u_`` columns, being a function of the seed alone).
    Run j uses scenario j // n_design and design row j % n_design.
    ``events`` (:class:`~.events.Event`) add their 0/1 columns after the outputs.
    ``columns``, if given, are the only columns of a chunk (``scenario`` and any
    output or event): for methods that read back a few columns of many runs.
    ``copula`` (a :class:`~spart_uq.probability.dependence.GaussianCopula`)
    correlates the on-demand rows, row by row, so chunking changes nothing; a
    stored design is correlated when it is made.  ``source``, an object with
    ``rows(start, stop)`` (e.g. a :class:`~spart_uq.probability.shapley.ShapleyDesign`),
    generates the design's rows on demand instead.
    """

    names: tuple
    dists: tuple
    scenarios: tuple
    model: dict
    gain: dict
    needs_gain: bool
    seed: int
    design: np.ndarray | None
    n_design: int
    chunk_rows: int
    test_model: str = "spart"
    events: tuple = ()
    columns: tuple = ()
    #: (names, (n_draws, k) draws) of a calibration's posterior (``[posterior]``), or None;
    #: design row r takes posterior row r of a seeded resampling of the draws
    posterior: tuple | None = None
    copula: object = None
    source: object = None
    #: index of ``design``'s first row in the whole design (a chunk's slice, :meth:`for_chunk`)
    design_start: int = 0
    #: the chunks' Arrow types and pandas metadata by column kind (:func:`arrow_template`),
    #: so that a worker describes its chunk without pandas; None: it imports pandas for it
    arrow: tuple | None = None

    @property
    def n_runs(self):
        return self.n_design * len(self.scenarios)

    @property
    def n_chunks(self):
        return -(-self.n_runs // self.chunk_rows)

    def for_chunk(self, i):
        """This task with only the design rows that chunk ``i`` reads: what a worker
        pool sends with each chunk, instead of the whole design every time.  The
        rows, and so the numbers, are the same."""
        self._check_chunk(i)
        if self.design is None:
            return self
        start, stop = i * self.chunk_rows, min((i + 1) * self.chunk_rows, self.n_runs)
        rows = np.arange(start, stop) % self.n_design
        lo, hi = int(rows.min()), int(rows.max()) + 1
        return replace(self, design=self.design[lo - self.design_start:hi - self.design_start],
                       design_start=lo)

    def _check_chunk(self, i):
        """IndexError naming the chunks there are, for an ``i`` past them: a chunk
        beyond the last would otherwise fail deep inside, on an empty selection."""
        if not 0 <= i < self.n_chunks:
            raise IndexError(f"chunk {i}: this task's chunks are 0 to {self.n_chunks - 1}")

    def unit_rows(self, start, stop):
        if self.design is not None:
            return self.design[start - self.design_start:stop - self.design_start]
        if self.source is not None:
            return self.source.rows(start, stop)
        u = random_rows(len(self.names), start, stop, seed=self.seed)
        return u if self.copula is None else self.copula.correlate(u)

    def __call__(self, i):
        """Chunk i: a DataFrame with run, scenario, u_<input> (designs), <input>, outputs."""
        if self._by_frame:
            import pandas as pd
            return pd.concat([self._evaluate(s_idx, sel, u) for s_idx, sel, u in self._parts(i)],
                             ignore_index=True)
        return as_frame(self._arrays(i))

    def table(self, i):
        """Chunk i as a pyarrow Table: ``pa.Table.from_pandas(self(i), preserve_index=False)``,
        its schema and pandas metadata included (so the same parquet bytes), made from
        the solver's arrays without the DataFrame, which a worker would otherwise build
        and convert for every chunk (docs/benchmarks.md, "The 10⁷-run command's bound").
        One difference: a NaN stays a float value, where ``from_pandas`` makes it a
        null; pandas reads both back as NaN."""
        import pyarrow as pa

        if self._by_frame:
            return pa.Table.from_pandas(self(i), preserve_index=False)
        arrays = self._arrays(i)
        schema = _chunk_schema(tuple((k, v.dtype) for k, v in arrays.items()), self.arrow)
        return pa.Table.from_arrays([_arrow(schema.field(k).type, v) for k, v in arrays.items()],
                                    schema=schema)

    @property
    def _by_frame(self):
        """Whether a chunk is made as a DataFrame (the test model's own status column,
        and the ``columns`` chunks' statuses as text), not from the solver's arrays."""
        return self.test_model == "ishigami" or bool(self.columns)

    def _parts(self, i):
        """(scenario, runs, unit rows) of each scenario that chunk ``i`` spans."""
        self._check_chunk(i)
        start, stop = i * self.chunk_rows, min((i + 1) * self.chunk_rows, self.n_runs)
        runs = np.arange(start, stop)
        for s_idx in np.unique(runs // self.n_design):
            sel = runs[runs // self.n_design == s_idx]
            yield int(s_idx), sel, self.unit_rows(sel[0] % self.n_design,
                                                  sel[-1] % self.n_design + 1)

    def _arrays(self, i):
        """Chunk i's columns, name -> (n,) array (statuses as codes into STATUS)."""
        parts = [self._chunk_arrays(s_idx, sel, u) for s_idx, sel, u in self._parts(i)]
        if len(parts) == 1:
            return parts[0]
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def outputs_at(self, s_idx, values):
        """The model's table (outputs, then events) at input ``values`` (name -> (n,)
        physical values) of scenario ``s_idx``: what a run computes, for callers
        that choose their own points (FORM, subset simulation)."""
        if self.test_model == "ishigami":
            return self._with_events(ishigami(values))
        return as_frame(self._output_arrays(s_idx, values))

    def _output_arrays(self, s_idx, values):
        scen = {k: v for k, v in self.scenarios[s_idx].items() if k != "row"}
        inputs = {**scen, **values}
        if self.needs_gain:
            res, _ = spin_gain_arrays(inputs, **self.gain, **self.model)
        else:
            res = simulate_arrays({k: v for k, v in inputs.items() if k not in GAS_INPUTS},
                                  **self.model)
        return self._with_events(res)

    def _with_events(self, res):
        """``res`` (a dict of arrays or a DataFrame) with each event's 0/1 column added."""
        for e in self.events:
            res[e.name] = e.indicator(np.asarray(res[e.output]))
        return res

    def _values(self, runs, u):
        """The physical inputs of ``runs`` at unit rows ``u`` (and a posterior's draws)."""
        values = {n: d.ppf(u[:, j]) for j, (n, d) in enumerate(zip(self.names, self.dists))}
        if self.posterior is not None:
            from ..probability.calibration import resample_rows
            names, draws = self.posterior
            rows = np.asarray(runs) % self.n_design
            joint = resample_rows(draws, int(rows[0]), int(rows[-1]) + 1, seed=self.seed)
            values.update({n: joint[:, j] for j, n in enumerate(names)})
        return values

    def _chunk_arrays(self, s_idx, runs, u):
        values = self._values(runs, u)
        return {**self._head(s_idx, runs, u, values), **self._output_arrays(s_idx, values)}

    def _head(self, s_idx, runs, u, values):
        """The columns before the outputs: run, scenario, u_<input> (designs), the inputs."""
        scen = {k: v for k, v in self.scenarios[s_idx].items() if k != "row"}
        head = {"run": runs, "scenario": np.full(runs.size, s_idx, np.int32)}
        if self.design is not None:  # the unit-cube point, to re-analyse with SALib
            head.update({f"u_{n}": u[:, j] for j, n in enumerate(self.names)})
        head.update(values)
        for k in ("M0", "M_ch", "V_ent"):
            if k not in values:
                head[k] = np.full(runs.size, scen.get(k, model.NOMINAL[k]))
        return head

    def _evaluate(self, s_idx, runs, u):
        """Chunk rows as a DataFrame, for the test model and the ``columns`` chunks."""
        import pandas as pd

        values = self._values(runs, u)
        res = self.outputs_at(s_idx, values)
        if self.columns:   # skips the inputs' columns and the concatenation
            return pd.DataFrame({c: (np.full(runs.size, s_idx, np.int32) if c == "scenario"
                                     else res[c].to_numpy()) for c in self.columns})
        head = pd.DataFrame(self._head(s_idx, runs, u, values))
        return pd.concat([head, res.reset_index(drop=True)], axis=1)


def _build_chunk_schema(columns, template=None):
    """The Arrow schema, pandas metadata included, of a chunk whose columns are
    ``columns`` ((name, numpy dtype) pairs): what ``pa.Schema.from_pandas`` gives
    its DataFrame (``as_frame`` of the arrays), to the byte.

    It depends on the names and dtypes alone, which every chunk of a study shares,
    so a worker derives it once.  With the ``template`` of :func:`arrow_template`
    (made where the task was, in the command's process) it is put together from
    each column kind's type and metadata, without pandas: the workers are forked
    without it, whose import was a large share of the preload they wait for
    (:mod:`spart_uq.runner.worker_preload`).  Without one, or for a dtype it does
    not hold, it is taken from an empty DataFrame.
    """
    import pyarrow as pa

    kinds = {k: (t, e) for k, t, e in template[1]} if template is not None else {}
    if any(_kind(name, dtype) not in kinds for name, dtype in columns):
        empty = {k: np.empty(0, dtype) for k, dtype in columns}
        return pa.Schema.from_pandas(as_frame(empty), preserve_index=False)
    fields, described = [], []
    for name, dtype in columns:
        kind, entry = kinds[_kind(name, dtype)]
        fields.append(pa.field(name, kind))
        entry = json.loads(entry)
        entry["name"] = entry["field_name"] = name   # their places in the entry kept
        described.append(entry)
    pandas = json.loads(template[0])
    pandas["columns"] = described
    return pa.schema(fields, metadata={b"pandas": json.dumps(pandas).encode("utf8")})


#: :func:`_build_chunk_schema`, once per (columns, template) in a process
_chunk_schema = functools.lru_cache(maxsize=32)(_build_chunk_schema)


def _kind(name, dtype):
    """A column's kind in :func:`arrow_template`: 'status' (codes of a status), or its dtype."""
    return "status" if name in STATUS_COLUMNS else str(np.dtype(dtype))


#: the dtypes of a chunk's columns that :func:`arrow_template` describes
TEMPLATE_DTYPES = ("float64", "int64", "int32", "int8", "bool")


def _build_arrow_template():
    """What :func:`_chunk_schema` needs to describe a chunk without pandas, from
    ``from_pandas`` of one empty column of each kind (each of :data:`TEMPLATE_DTYPES`,
    and a status): (the pandas metadata's JSON without its columns, ((kind, Arrow
    type, the column's metadata JSON), ...)).  Hashable and picklable: a field of
    :class:`Evaluator`, which the workers receive.  Imports pandas.
    """
    import pyarrow as pa

    columns = tuple((f"c{j}", np.dtype(d)) for j, d in enumerate(TEMPLATE_DTYPES))
    columns += (("status", np.dtype("int8")),)
    empty = {k: np.empty(0, dtype) for k, dtype in columns}
    schema = pa.Schema.from_pandas(as_frame(empty), preserve_index=False)
    pandas = json.loads(schema.metadata[b"pandas"])
    kinds = tuple((_kind(name, dtype), schema.field(name).type, json.dumps(entry))
                  for (name, dtype), entry in zip(columns, pandas["columns"]))
    pandas["columns"] = None
    return json.dumps(pandas), kinds


#: :func:`_build_arrow_template`, made once in a process
arrow_template = functools.lru_cache(maxsize=1)(_build_arrow_template)


def _arrow(kind, values):
    """One column as Arrow of type ``kind`` (``values``' dtype); a status's codes as
    its dictionary.

    The array's own memory is handed to Arrow (``from_buffers``), not passed to
    ``pa.array``, which imports pandas to ask whether the array is one of
    pandas' own: the workers never load pandas (:func:`_chunk_schema`).
    """
    import pyarrow as pa

    if pa.types.is_dictionary(kind):
        return pa.DictionaryArray.from_arrays(_plain(kind.index_type, values),
                                              _status_dictionary(kind.value_type))
    return _plain(kind, values)


def _plain(kind, values):
    """A numpy array of a fixed-width type (or bool) as the Arrow array of ``kind``, no nulls."""
    import pyarrow as pa

    values = np.ascontiguousarray(values)
    if values.dtype.kind == "b":   # Arrow packs booleans into bits
        data = np.packbits(values, bitorder="little")
    else:
        data = values
    return pa.Array.from_buffers(kind, len(values), [None, pa.py_buffer(data)])


def _build_status_dictionary(kind):
    """:data:`STATUS` as an Arrow array of ``kind``, string or large_string
    (pandas 2's categories give the one, pandas 3's the other): offsets and bytes."""
    import pyarrow as pa

    data = [s.encode("utf8") for s in STATUS]
    width = np.int64 if pa.types.is_large_string(kind) else np.int32
    offsets = np.cumsum([0] + [len(d) for d in data], dtype=width)
    return pa.Array.from_buffers(kind, len(data),
                                 [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))])


#: :func:`_build_status_dictionary`, once per kind in a process
_status_dictionary = functools.lru_cache(maxsize=2)(_build_status_dictionary)


def ishigami(values, a=7.0, b=0.1):
    """Ishigami's function Y = sin x1 + a sin^2 x2 + b x3^4 sin x1, as a model table."""
    import pandas as pd

    x1, x2, x3 = values["x1"], values["x2"], values["x3"]
    y = np.sin(x1) + a * np.sin(x2) ** 2 + b * x3 ** 4 * np.sin(x1)
    return pd.DataFrame({"Y": y, "status": "ok"})


def warm_up(variants, needs_gain):
    """Run each variant's model on two nominal rows: in a fresh worker this loads
    the numba kernels (from numba's cache) that its first chunk would otherwise
    wait for.  ``variants``: (model options, gain options) pairs.  The arrays'
    functions, as a chunk calls them: no DataFrame, so no pandas."""
    rows = {"V_ent": np.array([300.0, 450.0])}
    for mdl, gain in variants:
        if needs_gain:
            spin_gain_arrays(rows, **gain, **mdl)
        else:
            simulate_arrays(rows, **mdl)
