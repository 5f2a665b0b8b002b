"""Subcommands added by later modules (registered into :mod:`robosculpt.cli`)."""
