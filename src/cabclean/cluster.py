"""A Dask cluster's client, for the runs that hand their trials or stations to one."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cabclean.config import ConfigError

if TYPE_CHECKING:
    from dask.distributed import Client


def dask_client(scheduler: str) -> Client:
    """A client of the cluster at ``scheduler`` (tcp://host:port); ConfigError when Dask is
    not installed or the scheduler cannot be reached."""
    try:
        from dask.distributed import Client
    except ImportError as exc:
        raise ConfigError(
            "--scheduler: Dask is not installed; pip install 'cabclean[cluster]'"
        ) from exc
    try:
        return Client(scheduler)
    except (OSError, ValueError, TypeError) as exc:
        raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from exc
