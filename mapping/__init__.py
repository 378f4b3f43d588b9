"""Points in world ENU -> OctoMap occupancy -> obstacle boxes for the planning field.

Not built yet: see the perception and mapping issue.
"""
