"""Scenarios, metrics, the study runner, tables, plots and reports."""
