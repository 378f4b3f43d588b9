"""Depth sources (RealSense, TeraRanger Evo 64px, synthetic, dataset replay) -> DepthFrame.

Not built yet: see the perception and mapping issue.
"""
