"""Edge: one module per `fwnav` subcommand; each exposes ``register(subparsers)``."""
