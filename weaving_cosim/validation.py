"""Input validation shared by the public (plain Python) entry points: arrays and settings dataclasses."""

from __future__ import annotations

import numpy as np


def float_dtype(*values) -> np.dtype:
    """float32 when every input already is float32 (kept for the large-batch kernels), else float64."""
    if all(isinstance(v, np.ndarray) and v.dtype == np.float32 for v in values):
        return np.dtype(np.float32)
    return np.dtype(np.float64)


def as_finite_array(value, name: str, dtype=np.float64) -> np.ndarray:
    """``value`` as an array of ``dtype``; ValueError naming ``name`` if any entry is NaN or inf."""
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if not np.isfinite(arr).all():
        flat = arr.reshape(-1)
        i = int(np.flatnonzero(~np.isfinite(flat))[0])
        raise ValueError(f"{name} must be finite; found {flat[i]!r} at flat index {i} of shape {arr.shape}")
    return arr


def as_batch(value, name: str, width: int, dtype=np.float64) -> np.ndarray:
    """Finite array whose last axis has length ``width`` (leading axes are batch axes)."""
    arr = as_finite_array(value, name, dtype)
    if arr.ndim == 0 or arr.shape[-1] != width:
        raise ValueError(f"{name} must have shape (..., {width}), got shape {arr.shape}")
    return arr


def check_positive(values: np.ndarray, name: str) -> None:
    """Slip angles divide by the forward speed: require it > 0."""
    if values.size and not (values > 0.0).all():
        raise ValueError(f"{name} must be > 0 m/s (slip angles divide by it); min is {float(values.min())!r}")


def broadcast_batch(arrays: dict[str, np.ndarray]) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """Broadcast the leading (batch) axes of (..., k_i) arrays.

    Returns the batch shape and 2-D C-contiguous arrays with either prod(batch) rows or a single row
    (an input with one batch element is not copied out; kernels read its row 0, see ``row``).
    """
    try:
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays.values()))
    except ValueError as exc:
        shapes = ", ".join(f"{n}{a.shape}" for n, a in arrays.items())
        raise ValueError(f"batch axes do not broadcast: {shapes}") from exc
    flat = []
    for a in arrays.values():
        if int(np.prod(a.shape[:-1])) == 1:
            flat.append(np.ascontiguousarray(a.reshape(1, a.shape[-1])))
        else:
            flat.append(np.ascontiguousarray(np.broadcast_to(a, lead + a.shape[-1:]).reshape(-1, a.shape[-1])))
    return lead, flat


def check_number_fields(obj, *, skip: tuple[str, ...] = (), nonnegative: bool | tuple[str, ...] = (),
                        positive: tuple[str, ...] = (), why: str = "") -> None:
    """Validate the fields of a settings dataclass: every field not in ``skip`` (booleans are skipped) is a
    finite number; those in ``nonnegative`` (or all, if True) are >= 0; those in ``positive`` are > 0.
    ValueError names the class and the field (``why`` is appended to the >= 0 message)."""
    from dataclasses import fields

    cls = type(obj).__name__
    names = [f.name for f in fields(obj) if f.name not in skip]
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool):
            continue
        if not isinstance(value, (int, float)) or not np.isfinite(value):
            raise ValueError(f"{cls}.{name} must be a finite number, got {value!r}")
    for name in names if nonnegative is True else (nonnegative or ()):
        if getattr(obj, name) < 0:
            raise ValueError(f"{cls}.{name} must be >= 0{' ' + why if why else ''}, got {getattr(obj, name)!r}")
    for name in positive:
        if not getattr(obj, name) > 0:
            raise ValueError(f"{cls}.{name} must be > 0, got {getattr(obj, name)!r}")
