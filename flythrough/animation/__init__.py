"""flythrough.animation."""
