"""Argument checks that raise a ``ValueError`` naming the parameter and its value."""

import math

import numpy as np


def positive(name, value):
    """``value`` as a float; it must be finite and > 0."""
    v = finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return v


def non_negative(name, value):
    """``value`` as a float; it must be finite and >= 0."""
    v = finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return v


def finite(name, value):
    """``value`` as a float; it must be a finite real number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def positive_int(name, value):
    """``value`` as an int; it must be a whole number >= 1."""
    if isinstance(value, bool) or not float(value).is_integer() or value < 1:
        raise ValueError(f"{name} must be a positive whole number, got {value!r}")
    return int(value)


def finite_array(name, value, shape=None, dtype=float):
    """``value`` as a contiguous array of finite numbers with ``shape`` (None: any)."""
    arr = np.ascontiguousarray(value, dtype=dtype)
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].flat[0]
        raise ValueError(f"{name} must be finite, found {bad!r}")
    return arr


def one_of(name, value, choices):
    """``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {sorted(choices)!r}, got {value!r}")
    return value
