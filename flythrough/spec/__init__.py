"""flythrough.spec.shot."""
