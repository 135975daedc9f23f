"""
The options of the ``uav-planner figure`` command: which figure, its inputs, runs and output.

Shared by the ``figure`` subcommand of ``cli.py`` and ``make figures``
(:func:`paper.figures.main`), which give them to :func:`paper.figures.run_figure`. The map
options (``--map``, ``--config``, ``--origin``) are the command line's own. This module does
not import matplotlib, so that the command line starts without it.
"""

import argparse

#: Names of the figures, in the order of :mod:`paper.figures`' docstring.
FIGURES = ('city', 'regions', 'tradeoff', 'convergence', 'simplify')


def add_figure_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the figure's name and the options of :func:`paper.figures.run_figure`."""
    parser.add_argument('name', choices=FIGURES)
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of users and runs (default 0)')
    parser.add_argument('--n-users', type=int,
                        help='users (default 14/7/12/10 as in the paper)')
    parser.add_argument('--users', help='users file instead of random users (city, regions)')
    parser.add_argument('--seeds', type=int,
                        help='seeded instances (tradeoff, convergence; 5)')
    parser.add_argument('--out', help='PNG to write (default NAME.png)')
    parser.add_argument('--dpi', type=int, help='pixels per inch (default 100)')
    parser.add_argument('--method', help='optimizer (city: config; tradeoff: alg6; '
                        'convergence: ga, alg5, alg6 and default)')
    parser.add_argument('--iw', type=float,
                        help='priority exponent I_w (city, convergence: 2)')
    parser.add_argument('--altitude-m', type=float, help='flight altitude [m] (default: '
                        'tallest obstacle + 10 m)')
    parser.add_argument('--time-limit-s', type=float, help='bound of a run [s] (city: config; '
                        'tradeoff 60; convergence budget 10)')
    parser.add_argument('--iterations', type=int, help='iterations or restarts of a run '
                        '(city: config; tradeoff 200)')
    parser.add_argument('--height-tolerance-m', type=float, default=5.0,
                        help='simplify [m]')
    parser.add_argument('--gap-m', type=float, default=0.0, help='simplify [m]')
    parser.add_argument('--max-area-growth', type=float, help='simplify [-]')
