"""The ``outcrop`` command line: one entry point (``main``), one module per subcommand.

The top of the project: may import everything (the runtime, the simulator, the
benchmarks); nothing imports it.

Modules: ``main`` (the parser and the entry point), ``options`` (what the subcommands
share: points given as options, JSON output), ``fly`` with ``fly_args`` (``outcrop fly``),
``sim`` (``outcrop sim``), ``plan`` (``outcrop plan``), ``replay`` (``outcrop replay``),
``flight_plots`` (the pictures ``outcrop fly`` draws into a recording).
"""
