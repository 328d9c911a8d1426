"""The fingerprint of a loop built in Python: what a certificate names it by."""

from __future__ import annotations

import numpy as np

from ..expr import Expr
from .loop import ClosedLoop

__all__ = ["loop_fingerprint"]


def loop_fingerprint(loop: ClosedLoop) -> str:
    """sha256 of every number, expression and name that defines ``loop``: two loops with
    the same fingerprint certify and simulate alike (the ``spec_sha256`` of a loop built in
    Python)."""
    import hashlib

    h = hashlib.sha256()

    def feed(value: object) -> None:
        if isinstance(value, np.ndarray):
            arr = np.ascontiguousarray(value, dtype=float)
            h.update(f"array{arr.shape}".encode())
            h.update(arr.tobytes())
        elif isinstance(value, Expr):
            h.update(f"expr({value.to_source()})".encode())
        elif isinstance(value, dict):
            h.update(b"dict")
            for key in sorted(value, key=str):
                feed(str(key))
                feed(value[key])
        elif isinstance(value, (tuple, list)):
            h.update(f"seq{len(value)}".encode())
            for item in value:
                feed(item)
        elif hasattr(value, "__dataclass_fields__"):  # what it is, not where it was declared
            h.update(type(value).__name__.encode())
            for name, f in value.__dataclass_fields__.items():
                if f.compare:
                    feed(getattr(value, name))
        else:
            h.update(f"{type(value).__name__}:{value!r}".encode())

    feed(loop)
    return h.hexdigest()
