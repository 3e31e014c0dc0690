"""The run folder's tables as Arrow tables, built without pandas: the file DataFrame.to_parquet wrote.

results.parquet was written as ``pyarrow.Table.from_pandas(table, preserve_index=False)`` of the
contract's pandas table (contract.py). Importing pandas was a sixth of a cached rerun's time (docs/measurements.md,
"The default experiment: a cold run and its cached reruns"), and pyarrow imports pandas on its first ``pyarrow.array`` call from Python values
(to ask whether they are pandas objects), so the usual columns are assembled here from NumPy buffers:
the same types, values and nulls (``from_pandas`` semantics: NaN is a null) and the same ``pandas``
schema metadata, so pandas reads the file back with the contract's dtypes. A column whose values are
of another kind goes through ``pyarrow.array``, as ``from_pandas`` would convert it. tests/test_runner.py
checks that both write the same file.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pyarrow as pa

TEXT_DTYPES = ("object", "list", "strings")  # the contract's dtypes that pandas holds as Python objects


def table(columns: list[tuple[str, str, list[Any]]]) -> pa.Table:
    """An Arrow table of ``(name, contract dtype, values)`` columns, in order, as pyarrow makes it of the
    pandas table in those dtypes (contract._typed_table), the ``pandas`` schema metadata included."""
    arrays, described = [], []
    rows = len(columns[0][2]) if columns else 0
    for name, dtype, values in columns:
        if dtype in ("list", "strings") and not rows:
            dtype = "float64"  # what pandas makes of an empty list assigned to a table of no rows
        array = _column(values, dtype)
        arrays.append(array)
        described.append(
            {
                "name": name,
                "field_name": name,
                "pandas_type": _logical_type(array.type),
                "numpy_type": "object" if dtype in TEXT_DTYPES else dtype,
                "metadata": None,
            }
        )
    metadata = {
        "index_columns": [],
        "column_indexes": [],
        "columns": described,
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": _pandas_version(),
    }
    return pa.Table.from_arrays(
        arrays, names=[c[0] for c in columns], metadata={b"pandas": json.dumps(metadata).encode()}
    )


def _logical_type(kind: pa.DataType) -> str:
    """The metadata's ``pandas_type`` of an Arrow type, as pyarrow.pandas_compat.get_logical_type names it;
    that module is imported only for a type not made here (importing it took 30 ms: concurrent.futures)."""
    if pa.types.is_list(kind):
        return f"list[{_logical_type(kind.value_type)}]"
    named = {
        pa.string(): "unicode",
        pa.null(): "empty",
        pa.int64(): "int64",
        pa.float64(): "float64",
        pa.bool_(): "bool",
    }
    if kind in named:
        return named[kind]
    from pyarrow.pandas_compat import get_logical_type

    return get_logical_type(kind)


def _pandas_version() -> str:
    from aobench.provenance import versions  # read once per process, for the manifest too

    return versions()["pandas"]


def _column(values: list[Any], dtype: str) -> pa.Array:
    if dtype == "float64":
        data = np.array([_to_float(v) for v in values], dtype=np.float64)  # None becomes NaN
        return _primitive(pa.float64(), data, np.isnan(data))
    if dtype == "Int64":
        ints = [_to_int(v) for v in values]
        data = np.array([0 if v is None else v for v in ints], dtype=np.int64)
        return _primitive(pa.int64(), data, np.array([v is None for v in ints], dtype=bool))
    if dtype == "boolean":
        flags = [_to_bool(v) for v in values]
        bits = np.packbits(np.array([bool(v) for v in flags], dtype=bool), bitorder="little")
        return _primitive(pa.bool_(), bits, np.array([v is None for v in flags], dtype=bool), len(flags))
    if dtype in ("list", "strings"):
        return _lists([list(v) if isinstance(v, list | tuple) else [] for v in values])
    return _objects([None if _is_nan(v) else v for v in values])


def _primitive(kind: pa.DataType, data: np.ndarray, missing: np.ndarray, length: int | None = None) -> pa.Array:
    length = len(data) if length is None else length
    return pa.Array.from_buffers(kind, length, [_validity(missing), pa.py_buffer(data)], null_count=int(missing.sum()))


def _validity(missing: np.ndarray) -> pa.Buffer | None:
    """Arrow's validity bitmap (bit set: a value), or None when nothing is missing, as pyarrow leaves it."""
    return pa.py_buffer(np.packbits(~missing, bitorder="little")) if missing.any() else None


def _objects(values: list[Any]) -> pa.Array:
    """An object column: text and missing values as a string array (all missing: the null type), as
    pyarrow infers them; anything else through pyarrow.array (which may import pandas)."""
    if all(v is None for v in values):
        return pa.nulls(len(values))
    if all(v is None or isinstance(v, str) for v in values):
        return _strings(values)
    return pa.array(values, from_pandas=True)


def _strings(values: list[str | None]) -> pa.Array:
    encoded = [b"" if v is None else v.encode("utf-8") for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
    np.cumsum([len(b) for b in encoded], out=offsets[1:])
    if offsets[-1] >= 2**31:  # pyarrow would infer large_string
        return pa.array(values, from_pandas=True)
    missing = np.array([v is None for v in values], dtype=bool)
    buffers = [_validity(missing), pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(b"".join(encoded))]
    return pa.Array.from_buffers(pa.string(), len(values), buffers, null_count=int(missing.sum()))


def _lists(values: list[list[Any]]) -> pa.Array:
    """A list column (every entry a list): of floats, of text, or of nothing (the null type), as pyarrow
    infers them; anything else through pyarrow.array."""
    items = [item for entry in values for item in entry]
    offsets = np.zeros(len(values) + 1, dtype=np.int32)
    np.cumsum([len(entry) for entry in values], out=offsets[1:])
    offsets_array = pa.Array.from_buffers(pa.int32(), len(offsets), [None, pa.py_buffer(offsets)])
    if not items:
        child = pa.nulls(0)
    elif all(isinstance(v, float) for v in items):
        child = _column(items, "float64")
    elif all(isinstance(v, str) for v in items):
        child = _strings(items)
    else:
        return pa.array(values, from_pandas=True)
    return pa.ListArray.from_arrays(offsets_array, child)


def _is_nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _to_float(value: Any) -> float:
    """A value as pandas.to_numeric(errors="coerce") reads it: a number or numeric text, else NaN."""
    try:
        return math.nan if value is None else float(value)
    except (TypeError, ValueError):
        return math.nan


def _to_int(value: Any) -> int | None:
    """A value as pandas' astype("Int64") reads it: NaN and None are missing, a fractional float is refused."""
    if value is None or _is_nan(value):
        return None
    if isinstance(value, float) and not value.is_integer():
        raise TypeError(f"cannot store {value!r} in an integer column")
    return int(value)


def _to_bool(value: Any) -> bool | None:
    """A value as pandas' astype("boolean") reads it: NaN and None are missing, text is refused."""
    if value is None or _is_nan(value):
        return None
    if isinstance(value, str):
        raise TypeError(f"cannot store {value!r} in a boolean column")
    return bool(value)
