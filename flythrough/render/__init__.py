"""flythrough.run.driver."""
