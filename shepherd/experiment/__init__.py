"""Experiments: evaluation protocol, statistics, reports and plots."""
