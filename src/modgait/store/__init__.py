"""The SQLite run store: plain data in, DataFrames out."""

__all__ = ["export", "runstore", "schema"]
