"""optimo-rt: optimization-guided editing of keyframed character motion.

The optimizer changes only tangent handles (angle and the two handle lengths of each key);
keys never move.
"""

__version__ = "0.1.0"
