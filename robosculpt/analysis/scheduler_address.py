"""A Dask scheduler's address as a user gives it: ``tcp://HOST:PORT``, ``HOST:PORT``, or a scheduler file.

A batch system's jobs (SLURM, PBS) find their scheduler through the file ``dask scheduler --scheduler-file F``
writes; ``--scheduler F`` reads its address from it.
"""

from __future__ import annotations

import os

from ..errors import InvalidInput

__all__ = ["check_scheduler_address", "scheduler_file_address", "MAX_SCHEDULER_FILE"]

#: Largest scheduler file read (bytes): ``dask scheduler --scheduler-file`` writes a few hundred.
MAX_SCHEDULER_FILE = 1 << 16


def scheduler_file_address(path: str, field: str = "scheduler") -> str:
    """The address in a scheduler file (JSON, ``{"address": "tcp://HOST:PORT", ...}``), as ``dask scheduler
    --scheduler-file F`` writes it: the way a batch system's jobs (SLURM, PBS) find a scheduler started in one.

    Raises:
        InvalidInput: the file is too big, not JSON, or has no address (naming ``field``).
    """
    import json

    from .._validate import read_text

    text = read_text(path, field, MAX_SCHEDULER_FILE, "scheduler file")
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError):
        raise InvalidInput("the scheduler file is not JSON", field=field, value=path, expected="a dask scheduler file") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("address"), str):
        raise InvalidInput("the scheduler file has no address", field=field, value=path, expected='{"address": "tcp://..."}')
    return str(doc["address"])


def check_scheduler_address(address: str, field: str = "scheduler") -> str:
    """``tcp://HOST:PORT`` (or ``HOST:PORT``, or a scheduler file naming one) checked for its form, not yet for an answer."""
    if not isinstance(address, str) or not address.strip():
        raise InvalidInput("must be a scheduler address", field=field, value=address, expected="tcp://HOST:PORT")
    text = address.strip()
    if "://" not in text and os.path.isfile(text):  # a scheduler file: its address, checked as if given
        text = scheduler_file_address(text, field).strip()
    if "://" not in text:
        text = "tcp://" + text
    proto, _, rest = text.partition("://")
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "tls", "inproc", "ucx", "ws", "wss") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InvalidInput("not a scheduler address", field=field, value=address, expected="tcp://HOST:PORT")
    return text
