"""A second truth generator, independent of ``twin.sim`` and ``twin.physics``: the string as
a distributed torsional wave equation (seed 001_f77267d81116d73d), its bit laws and effects
written again, and sensors as a rig has them.

Logs from it are what the twin's methods are validated on: a lumped model is never exactly
right about them, as about a real string.
"""
