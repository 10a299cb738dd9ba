"""Errors raised by the scene pipeline (bad or missing input data)."""

from __future__ import annotations


class DataError(ValueError):
    """Input data is missing or malformed; the message names the file and the problem."""
