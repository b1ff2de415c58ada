"""flythrough.scene.load."""
