"""The ``wsph`` command line: ``wsph --version``, ``wsph kernels``, ``wsph run``, ``wsph scenes``."""

from __future__ import annotations

import argparse
import sys

from . import __version__


def _cmd_kernels(args) -> int:
    from . import kernels

    print(f"{'name':<16} {'support':>8}  {'sigma 1D':>10} {'sigma 2D':>10} {'sigma 3D':>10}  description")
    for name in kernels.names():
        k = kernels.get(name)
        sig = " ".join(f"{s:10.6f}" for s in k.sigma)
        print(f"{name:<16} {k.support:>6g} h  {sig}  {k.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wsph", description="Smoothed particle hydrodynamics on NVIDIA Warp.")
    parser.add_argument("--version", action="version", version=f"wsph {__version__}")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("kernels", help="list the smoothing kernels")
    p.set_defaults(func=_cmd_kernels)
    return parser


def main(argv=None) -> int:
    """Entry point; returns the exit status (0 on success)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
