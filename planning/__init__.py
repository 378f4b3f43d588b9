"""Obstacle boxes -> sigmoid potential field -> planners (gradient, safe-zone, moving points,
OMPL fallback) -> path and metrics."""
