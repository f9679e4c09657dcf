"""``python -m double_integrator_ros <command> ...``: the command-line tools in one place.

Each command is also an installed executable of the same name (``ros2 run
double_integrator_ros <command>`` on a colcon install).
"""

from __future__ import annotations

import importlib
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    'replay': ('double_integrator_ros.cli.replay', 'replay a bag, evaluate against ground truth'),
    'sweep': ('double_integrator_ros.cli.sweep', 'frequency sweep: gain/phase, Bode plots, CSV'),
    'figures': ('double_integrator_ros.cli.figures', "the paper's figures, paper vs converged"),
    'simulate': ('double_integrator_ros.cli.simulate', 'time-domain scenario (Section IV)'),
    'tune': ('double_integrator_ros.cli.tune', 'choose epsilon and alpha3 for a band'),
    'tune-bags': ('double_integrator_ros.cli.tune_bags',
                  'cross-validated parameter tuning over many bags (local or Dask)'),
    'warm-cache': ('double_integrator_ros.cli.warm_cache',
                   'compile the numba kernels ahead (an install step)'),
}


def main(argv: list[str] | None = None) -> int:
    """Dispatch to a command's ``main(argv)``."""
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ('-h', '--help'):
        print('usage: python -m double_integrator_ros COMMAND [options]\n\ncommands:')
        for name, (_, text) in COMMANDS.items():
            print(f'  {name:<10} {text}')
        return 0 if args else 2
    name = args[0]
    if name not in COMMANDS:
        print(f'unknown command {name!r}; one of: {", ".join(COMMANDS)}', file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(args[1:]) or 0)


if __name__ == '__main__':
    sys.exit(main())
