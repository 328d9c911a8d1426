"""Dask clusters for sweeps: the scheduler's address checked before any work, and a
cluster without workers given up on after a timeout instead of waited for forever
(issue 24.8).

``spikecert sweep --dask-scheduler ADDRESS`` and ``--dask-local N`` use
:func:`check_address`, :func:`connect` and :class:`WorkerWatch`; from Python, pass
``WorkerWatch(client, timeout)`` as ``watchdog`` to
:func:`~spikecert.sweep.run.run_plan`.  Dask's ``distributed`` is optional
(``spikecert[sweep]``) and imported by the functions that need it.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from contextlib import ExitStack
from typing import Any

from .._optional import require
from ..errors import SpecError

__all__ = ["DEFAULT_TIMEOUT", "check_address", "connect", "WorkerWatch"]

#: Seconds to wait for the scheduler to answer, for a first worker, and for a worker to
#: come back when the cluster has none left (``--dask-timeout``).
DEFAULT_TIMEOUT = 60.0

_OPTION = "--dask-scheduler"


def _expected(schemes: list[str]) -> str:
    return (f"a scheduler address PROTOCOL://HOST:PORT, PROTOCOL one of {', '.join(schemes)} (tcp when left out) "
            "and PORT a number 1-65535, e.g. tcp://10.0.0.5:8786")


def check_address(address: str) -> str:
    """``address`` when Dask's ``distributed`` can connect to it, else a SpecError
    naming ``--dask-scheduler`` and what is expected: a protocol ``distributed`` knows
    (``distributed.comm.registry``), a host, and a port 1-65535 for the host-and-port
    protocols (tcp, tls, ws, wss; the address parsed by ``distributed.comm``'s own
    ``parse_address`` and ``get_address_host_port``)."""
    require("distributed", "sweep", _OPTION)
    from distributed.comm import parse_address, registry

    schemes = sorted(registry.backends)
    expected = _expected(schemes)
    if not address:
        raise SpecError("is empty", path=_OPTION, expected=expected)
    if address != address.strip() or any(c.isspace() for c in address):
        raise SpecError("has white space in it", path=_OPTION, found=address, expected=expected)
    scheme, location = parse_address(address, strict=False)
    if scheme not in schemes:
        raise SpecError(f"has the unknown protocol {scheme!r}", path=_OPTION, found=address, expected=expected)
    try:
        host, port = registry.get_backend(scheme).get_address_host_port(location)
    except NotImplementedError:  # inproc, ucx: addresses without a host and port to check here
        return address
    except ValueError:
        host, port = None, None
    text = location.rpartition(":")[2] if ":" in location else ""
    if port is None or not text.isdigit() or not 1 <= int(port) <= 65535:
        what = "no port" if not text else f"the port {text!r}, not a number 1-65535"
        raise SpecError(f"has {what}", path=_OPTION, found=address, expected=expected)
    if not host:
        raise SpecError("has no host", path=_OPTION, found=address, expected=expected)
    return address


def connect(stack: ExitStack, *, address: str | None = None, local_workers: int | None = None,
            timeout: float = DEFAULT_TIMEOUT) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address`` (checked by
    :func:`check_address`), or of a local cluster of ``local_workers`` processes;
    closed (with the cluster) by ``stack``.  It has a worker when returned.

    Raises
    ------
    SpecError
        When the scheduler does not answer within ``timeout`` seconds, or no worker
        joins it within ``timeout`` seconds.
    """
    distributed = require("distributed", "sweep", "a Dask cluster")
    if address is None:
        cluster = stack.enter_context(distributed.LocalCluster(
            n_workers=local_workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR))
        client = stack.enter_context(distributed.Client(cluster, timeout=timeout))
        where = "--dask-local"
    else:
        check_address(address)
        try:
            client = stack.enter_context(distributed.Client(address, timeout=timeout))
        except OSError as exc:
            raise SpecError(f"cannot be reached ({exc})", path=_OPTION, found=address,
                            expected="the address of a running Dask scheduler, or a longer --dask-timeout") from None
        where = _OPTION
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise SpecError(f"has no worker after {timeout:g} s", path=where, found=address,
                        expected="a cluster with workers (`dask worker ADDRESS` starts one), or a longer "
                                 "--dask-timeout") from None
    return client


class WorkerWatch:
    """A watchdog for :func:`~spikecert.sweep.run.run_plan`: called while tasks are
    pending, it raises a SpecError once the cluster has had no worker for ``timeout``
    seconds (every worker died or left, or the scheduler stopped answering), instead of
    the sweep waiting for them forever.

    Parameters
    ----------
    client
        The ``distributed.Client`` the sweep runs on.
    timeout
        Seconds without a worker before giving up (``--dask-timeout``).
    option
        The option named by the error (``--dask-scheduler`` or ``--dask-local``).
    clock
        The time source (``time.monotonic``).
    """

    def __init__(self, client: Any, timeout: float, *, option: str = _OPTION,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not (math.isfinite(timeout) and timeout > 0):
            raise SpecError("must be positive", path="--dask-timeout", found=timeout)
        self.client, self.timeout, self.option, self.clock = client, timeout, option, clock
        self._alone_since: float | None = None

    def _workers(self) -> int:
        try:
            return len(self.client.nthreads())  # a round trip to the scheduler
        except Exception:  # noqa: BLE001 - a scheduler that does not answer has no worker to offer
            return 0

    def __call__(self) -> None:
        if self._workers():
            self._alone_since = None
            return
        now = self.clock()
        if self._alone_since is None:
            self._alone_since = now
        elif now - self._alone_since >= self.timeout:
            raise SpecError(f"has had no worker for {self.timeout:g} s with tasks of the sweep still pending (every "
                            "worker died or left, or the scheduler stopped answering)", path=self.option,
                            expected="workers that stay up (check their logs: memory, restarts), or a longer "
                                     "--dask-timeout")
