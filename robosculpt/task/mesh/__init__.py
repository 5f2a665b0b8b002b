"""Mesh cavities (issue 14): the opening, the loader, layers, axis search, distance fields, timing, the tool and the task."""
