"""flythrough.output."""
