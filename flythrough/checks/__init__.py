"""flythrough.checks."""
