"""Comparison tools: inputs and the independent reference dynamics."""
