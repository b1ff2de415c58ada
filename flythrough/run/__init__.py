"""flythrough.run."""
