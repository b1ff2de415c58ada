"""flythrough: offline camera flythroughs from a few keyframes.

Data flow: spec -> curves -> timing -> poses -> renderer -> frames -> video.

Names used throughout:
    u     curve parameter in [0, 1]; segment k of S covers [k/S, (k+1)/S]
    s     distance along a path, in scene length units
    t     normalised time in [0, 1]
    time  seconds
Poses are camera-to-world (4, 4) float64 matrices in the OpenGL convention (the camera looks along
its -Z axis, +Y is up), as pyrender uses them. Arrays are float64 and vectorised over their first axes.
"""

__version__ = "0.1.0"
