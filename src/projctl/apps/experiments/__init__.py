"""The reproduction of the paper's experiment."""

from .aghili import RUNS, reproduce, summary_table

__all__ = ["RUNS", "reproduce", "summary_table"]
