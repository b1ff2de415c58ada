"""flythrough.gl.offscreen."""
