"""Edge: `fwnav design`: the design-space search (the parser and the run live in :mod:`fwnav.design.cli`)."""

from __future__ import annotations

from fwnav.design.cli import add_parser


def register(subparsers) -> None:
    add_parser(subparsers)
