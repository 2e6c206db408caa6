"""Where campaign tasks may run: the checks of ``--workers`` and ``--scheduler``.

Kept apart from :mod:`.execution` (which imports the simulators) and light to import, so
that ``campaign run`` refuses a bad option at once, before the campaign and its barriers
are loaded. Nothing here starts a process; :func:`probe_scheduler` opens one connection.
"""

from __future__ import annotations

import asyncio
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserInputError
from ..parallel import default_processes

__all__ = [
    "DEFAULT_CONNECT_TIMEOUT",
    "SCHEDULER_SCHEMES",
    "SchedulerSecurity",
    "WORKERS_PER_CORE",
    "check_execution",
    "check_scheduler_address",
    "max_workers",
    "probe_scheduler",
]

#: Seconds to wait for an external scheduler before giving up.
DEFAULT_CONNECT_TIMEOUT = 5.0
#: Most worker processes of the embedded cluster per usable core (:func:`max_workers`).
WORKERS_PER_CORE = 4
#: Address schemes of an external scheduler.
SCHEDULER_SCHEMES = ("tcp", "tls")
_ADDRESS = re.compile(r"^(?P<scheme>[a-z][a-z0-9+.-]*)://(?P<host>\[[0-9a-fA-F:.]+\]|[A-Za-z0-9._-]+)"
                      r":(?P<port>[0-9]{1,5})/?$")  # fmt: skip


def max_workers() -> int:
    """Most worker processes of the embedded cluster: :data:`WORKERS_PER_CORE` per core.

    Each worker is a process with one thread; more of them than cores only add start-up
    time and memory, and a number in the thousands would not start within any time limit.
    """
    return WORKERS_PER_CORE * default_processes()


@dataclass(frozen=True)
class SchedulerSecurity:
    """TLS credentials of the client of an external scheduler (``tls://`` addresses).

    Attributes
    ----------
    ca_file : Path, optional
        Certificate of the authority that signed the cluster's certificates (PEM).
    cert, key : Path, optional
        This client's certificate and private key (PEM); ``key`` may be left out when
        ``cert`` holds both.

    Without any of them, Dask's configuration ``distributed.comm.tls.ca-file``,
    ``.client.cert`` and ``.client.key`` (``~/.config/dask/*.yaml`` or the
    ``DASK_DISTRIBUTED__COMM__TLS__...`` variables) applies.
    """

    ca_file: Path | None = None
    cert: Path | None = None
    key: Path | None = None

    @property
    def given(self) -> bool:
        return any(v is not None for v in (self.ca_file, self.cert, self.key))

    def security(self, scheme: str):
        """The :class:`distributed.security.Security` of the client (one-line errors)."""
        from distributed.security import Security

        if not self.given:
            sec = Security()
            if scheme == "tls" and not (sec.tls_ca_file and sec.tls_client_cert):
                raise UserInputError(
                    "--scheduler tls://...: no TLS credentials; give --tls-ca-file and "
                    "--tls-cert (and --tls-key), or set distributed.comm.tls.ca-file and "
                    "distributed.comm.tls.client.cert in the Dask configuration"
                )
            return sec
        if scheme != "tls":
            raise UserInputError(
                "--tls-ca-file, --tls-cert and --tls-key are for a tls:// scheduler address; "
                f"this one is {scheme}://"
            )
        for option, path in (("--tls-ca-file", self.ca_file), ("--tls-cert", self.cert),
                             ("--tls-key", self.key)):  # fmt: skip
            if path is None:
                if option == "--tls-key":
                    continue
                raise UserInputError(f"{option} is missing: a TLS client needs --tls-ca-file "
                                     "and --tls-cert (and --tls-key unless the certificate "
                                     "file holds the key)")  # fmt: skip
            if not Path(path).is_file() or not os.access(path, os.R_OK):
                raise UserInputError(f"{option} {path}: not a readable file")
        kwargs = {"tls_ca_file": str(self.ca_file), "tls_client_cert": str(self.cert)}
        if self.key is not None:
            kwargs["tls_client_key"] = str(self.key)
        try:
            return Security(require_encryption=True, **kwargs)
        except (OSError, ValueError, TypeError) as exc:
            raise UserInputError(f"TLS credentials of --scheduler: {exc}") from None


def check_scheduler_address(address: str) -> str:
    """The scheme of a valid external scheduler address; a one-line error otherwise."""
    m = _ADDRESS.match(address)
    if m is None:
        scheme = address.split("://", 1)[0] if "://" in address else None
        if scheme is not None and scheme not in SCHEDULER_SCHEMES:
            raise UserInputError(
                f"--scheduler {address!r}: scheme {scheme}:// is not a Dask scheduler "
                f"address; use tcp://HOST:PORT or tls://HOST:PORT"
            )
        raise UserInputError(
            f"--scheduler {address!r}: expected an address like tcp://127.0.0.1:8786 or "
            "tls://HOST:PORT (host and a port number)"
        )
    scheme, port = m["scheme"], int(m["port"])
    if scheme not in SCHEDULER_SCHEMES:
        raise UserInputError(
            f"--scheduler {address!r}: scheme {scheme}:// is not a Dask scheduler address; "
            "use tcp://HOST:PORT or tls://HOST:PORT"
        )
    if not 1 <= port <= 65535:
        raise UserInputError(f"--scheduler {address!r}: port {port} is not in 1..65535")
    return scheme


async def _identity(address: str, connection_args: dict, timeout: float) -> dict:
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout, **connection_args)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def probe_scheduler(address: str, security, timeout: float) -> None:
    """Ask ``address`` who it is, within ``timeout`` seconds; a one-line error unless a
    Dask scheduler answers (the bound covers connecting, the TLS and Dask handshakes and
    the answer, so a server that accepts and then stays silent cannot hold the run)."""
    args = security.get_connection_args("client")

    async def bounded() -> Any:
        return await asyncio.wait_for(_identity(address, args, timeout), timeout)

    hint = "; start one with `dask scheduler` or omit --scheduler for an embedded cluster"
    try:
        reply = asyncio.run(bounded())
    except (TimeoutError, OSError):  # nothing listening, or a listener that stays silent
        raise UserInputError(
            f"--scheduler {address}: no Dask scheduler answered within {timeout:g} s{hint}"
        ) from None
    except Exception as exc:  # noqa: BLE001 - whatever the peer did, it is not a scheduler
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise UserInputError(
            f"--scheduler {address}: not a Dask scheduler ({type(exc).__name__}: {reason}){hint}"
        ) from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise UserInputError(
            f"--scheduler {address}: the peer answered but is not a Dask scheduler{hint}"
        )


def check_execution(scheduler: str | None, workers: int | None,
                    security: SchedulerSecurity | None = None):  # fmt: skip
    """Check ``--scheduler``, ``--workers`` and the TLS options together, starting nothing.

    Returns the :class:`distributed.security.Security` of a client of ``scheduler``
    (``None`` without one).

    Raises
    ------
    UserInputError
        A negative or too large worker count, both options, a malformed address or one of
        another scheme, TLS options without a ``tls://`` scheduler, missing credentials.
    """
    if workers is not None and workers < 0:
        raise UserInputError(f"--workers must be >= 0, got {workers}")
    if workers is not None and workers > max_workers():
        raise UserInputError(
            f"--workers {workers}: at most {max_workers()} worker processes here "
            f"({WORKERS_PER_CORE} per core, {default_processes()} core(s)); more only add "
            "start-up time and memory"
        )
    if scheduler is not None and workers is not None:
        raise UserInputError("give --scheduler or --workers, not both")
    options = security or SchedulerSecurity()
    if scheduler is None:
        if options.given:
            raise UserInputError("--tls-ca-file, --tls-cert and --tls-key need --scheduler")
        return None
    return options.security(check_scheduler_address(scheduler))
