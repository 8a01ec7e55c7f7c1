"""Assembling the paper's tables and figures from evaluated results."""
