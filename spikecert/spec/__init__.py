"""Spec files: load, validate, build the model."""

from .loader import load_spec as load_spec
from .loader import load_spec_data as load_spec_data

__all__ = ["load_spec", "load_spec_data"]
