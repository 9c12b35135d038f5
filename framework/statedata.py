"""A component's state as declared data: what a checkpoint holds, readable without running any code.

``get_state()`` returns *plain data*: nested ``dict`` (``str`` or ``int`` keys), ``list`` and ``tuple``
of numpy arrays (any dtype but ``object``), numpy scalars, ``bool``, ``int`` (any size, e.g. a numpy
generator's ``bit_generator.state``), ``float``, ``str``, ``bytes`` and ``None``. Nothing else: no
class instances, no functions, no pickles.

:func:`encode` splits such a value into a JSON tree and a flat dict of arrays (for an ``.npz`` written
with ``allow_pickle=False``); :func:`decode` rebuilds it exactly: same types, dtypes, shapes and bits.
Every node of the tree is a JSON value or a one-key object naming what it is::

    {"dict": [[key, node], ...]}   {"tuple": [node, ...]}   {"array": "a3"}   {"scalar": "a4"}
    {"bytes": "a5"}   {"int": "0x...(hex, beyond 64 bits)"}   {"float": "nan" | "inf" | "-inf"}
"""

from __future__ import annotations

import io
import math
import zipfile
from typing import Any

import numpy as np

MAX_DEPTH = 100
_BIG = 2**63


class NotData(TypeError):
    """A value that the state format cannot hold; ``path`` says where it sits."""

    def __init__(self, path: str, what: str):
        self.path = path
        super().__init__(f"{path}: {what}")


class BadTree(ValueError):
    """A checkpoint's tree is not one that :func:`encode` writes."""


def _type_name(value: Any) -> str:
    t = type(value)
    return t.__qualname__ if t.__module__ == "builtins" else f"{t.__module__}.{t.__qualname__}"


def encode(value: Any, path: str = "state") -> tuple[Any, dict[str, np.ndarray]]:
    """(JSON tree, arrays by name) of a plain-data value; raises NotData naming the first bad part.

    The walk is a module-level function, not a closure: a recursive closure is a reference cycle,
    and through it the arrays of every checkpoint stayed alive until the cyclic garbage collector
    ran (a paper-scale run grew by a state's size, about 120 MB, per frame). An array object met twice
    is stored once and decoded as one object (after a window the scheduler's previous and published
    outputs are the same arrays: 47 of a paper-scale checkpoint's 172 MB were that copy)."""
    arrays: dict[str, np.ndarray] = {}
    return _encode(value, path, 0, (arrays, {})), arrays


_Store = tuple[dict[str, np.ndarray], dict[int, str]]  # the arrays by key, and each array's key by id


def _store(array: np.ndarray, where: str, store: _Store) -> str:
    arrays, keys = store
    if id(array) in keys:  # every array met stays in arrays until the end: its id is not reused meanwhile
        return keys[id(array)]
    if array.dtype.hasobject:
        raise NotData(
            where, f"an array of dtype {array.dtype} holds Python objects; use a numeric, bool or string dtype"
        )
    key = keys[id(array)] = f"a{len(arrays)}"
    arrays[key] = array
    return key


def _encode(v: Any, where: str, depth: int, store: _Store) -> Any:
    if depth > MAX_DEPTH:
        raise NotData(where, f"nested deeper than {MAX_DEPTH} levels")
    t = type(v)
    if v is None or t is bool or t is str:
        return v
    if t is int:
        return v if -_BIG <= v < _BIG else {"int": hex(v)}
    if t is float:
        return v if math.isfinite(v) else {"float": repr(v)}
    if t is bytes:
        return {"bytes": _store(np.frombuffer(v, dtype=np.uint8).copy(), where, store)}
    if t is np.ndarray:
        return {"array": _store(v, where, store)}
    if isinstance(v, np.generic):
        return {"scalar": _store(np.asarray(v), where, store)}
    if t is list:
        return [_encode(x, f"{where}[{i}]", depth + 1, store) for i, x in enumerate(v)]
    if t is tuple:
        return {"tuple": [_encode(x, f"{where}[{i}]", depth + 1, store) for i, x in enumerate(v)]}
    if t is dict:
        items = []
        for k, x in v.items():
            if type(k) not in (str, int):
                raise NotData(where, f"key {k!r} is a {_type_name(k)}; keys are str or int")
            items.append([k, _encode(x, f"{where}.{k}" if type(k) is str else f"{where}[{k}]", depth + 1, store)])
        return {"dict": items}
    raise NotData(
        where,
        f"a {_type_name(v)} is not plain data (allowed: dict, list, tuple, numpy arrays "
        f"and scalars, bool, int, float, str, bytes, None)",
    )


def check(value: Any, path: str = "state") -> None:
    """Raise NotData unless ``value`` is plain data."""
    encode(value, path)


def decode(tree: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The value that :func:`encode` turned into ``tree`` and ``arrays``; raises BadTree otherwise."""
    return _decode(tree, 0, arrays)


def _array(key: Any, arrays: dict[str, np.ndarray]) -> np.ndarray:
    if not isinstance(key, str) or key not in arrays:
        raise BadTree(f"the tree names an array {key!r} that the state file does not hold")
    return arrays[key]


def _decode(node: Any, depth: int, arrays: dict[str, np.ndarray]) -> Any:
    if depth > MAX_DEPTH:
        raise BadTree(f"nested deeper than {MAX_DEPTH} levels")
    t = type(node)
    if node is None or t in (bool, str, int, float):
        return node
    if t is list:
        return [_decode(x, depth + 1, arrays) for x in node]
    if t is not dict or len(node) != 1:
        raise BadTree(f"unexpected node {str(node)[:60]!r}")
    ((tag, val),) = node.items()
    if tag == "dict" and type(val) is list:
        out = {}
        for item in val:
            if type(item) is not list or len(item) != 2 or type(item[0]) not in (str, int):
                raise BadTree(f"unexpected dict item {str(item)[:60]!r}")
            out[item[0]] = _decode(item[1], depth + 1, arrays)
        return out
    if tag == "tuple" and type(val) is list:
        return tuple(_decode(x, depth + 1, arrays) for x in val)
    if tag == "int" and type(val) is str:
        try:
            return int(val, 16)
        except ValueError:
            raise BadTree(f"not a hexadecimal integer: {val[:60]!r}") from None
    if tag == "float" and val in ("nan", "inf", "-inf"):
        return float(val)
    if tag == "array":
        return _array(val, arrays)
    if tag == "scalar":
        a = _array(val, arrays)
        if a.ndim != 0:
            raise BadTree(f"scalar {val} has shape {a.shape}")
        return a[()]
    if tag == "bytes":
        a = _array(val, arrays)
        if a.dtype != np.uint8 or a.ndim != 1:
            raise BadTree(f"bytes {val} are stored as {a.dtype} {a.shape}")
        return a.tobytes()
    raise BadTree(f"unexpected node {str(node)[:60]!r}")


def save_arrays(file, arrays: dict[str, np.ndarray]) -> None:
    """Write arrays as an uncompressed ``.npz`` without pickles (``file``: path or binary file)."""
    np.savez(file, allow_pickle=False, **arrays)


def load_arrays(file) -> dict[str, np.ndarray]:
    """Read an ``.npz`` written by :func:`save_arrays` (path or seekable binary file); never unpickles.

    Raises ValueError when it is not such a file.
    """
    try:
        with zipfile.ZipFile(file) as z:
            total = sum(i.compress_size for i in z.infolist())
            for info in z.infolist():  # stored, not compressed: nothing expands beyond the file's size
                if info.compress_type != zipfile.ZIP_STORED or info.file_size > total:
                    raise ValueError(f"member {info.filename} is compressed")
        if hasattr(file, "seek"):
            file.seek(0)
        with np.load(file, allow_pickle=False) as z:
            return {name: z[name] for name in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise ValueError(f"not a readable array file ({type(exc).__name__}: {exc})") from None


def roundtrip(value: Any) -> Any:
    """``value`` through the checkpoint format (encode, npz, decode): what a resumed run gets back."""
    tree, arrays = encode(value)
    buf = io.BytesIO()
    save_arrays(buf, arrays)
    buf.seek(0)
    return decode(tree, load_arrays(buf))


def difference(a: Any, b: Any, path: str = "state") -> str | None:
    """Where two plain-data values differ in type, dtype, shape or bits (None when identical)."""
    if type(a) is not type(b):
        return f"{path}: {_type_name(a)} became {_type_name(b)}"
    if isinstance(a, (np.ndarray, np.generic)):
        a, b = np.asarray(a), np.asarray(b)
        if a.dtype != b.dtype or a.shape != b.shape:
            return f"{path}: {a.dtype}{a.shape} became {b.dtype}{b.shape}"
        return None if a.tobytes() == b.tobytes() else f"{path}: the array's bits differ"
    if isinstance(a, float):
        same = a.hex() == b.hex() or (math.isnan(a) and math.isnan(b))
        return None if same else f"{path}: {a!r} became {b!r}"
    if isinstance(a, dict):
        if list(a) != list(b):
            return f"{path}: keys {list(a)} became {list(b)}"
        for k in a:
            found = difference(a[k], b[k], f"{path}.{k}")
            if found:
                return found
        return None
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return f"{path}: length {len(a)} became {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            found = difference(x, y, f"{path}[{i}]")
            if found:
                return found
        return None
    return None if a == b else f"{path}: {a!r} became {b!r}"
