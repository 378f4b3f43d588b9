"""outcrop: fly a quadrotor close to rock faces without hitting them.

The code is one namespace whose parts live in folders at the repository's top level
(``pyproject.toml`` maps each package name to its folder):

- ``outcrop.perception`` (``perception/``): depth sources → depth frames → points;
- ``outcrop.mapping`` (``mapping/``): points → OctoMap → obstacle boxes;
- ``outcrop.planning`` (``planning/``): boxes → sigmoid field → planners → paths;
- ``outcrop.flight`` (``flight/``): the flight runtime, and in subpackages the simulated
  PX4, the benchmarks and the ``outcrop`` command line.

Importing this package loads nothing else.
"""

__version__ = "0.1.0"
