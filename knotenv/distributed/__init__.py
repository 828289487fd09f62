"""Running knotenv on a Ray cluster: distributed evaluation, SB3 rollouts in Ray actors, Tune sweeps.

Ray is an optional dependency (``pip install -e ".[ray]"``): these modules import it only when a Ray path
runs, so the command-line tools can name them without it. An address with no cluster behind it ends in
:class:`NoRayCluster`, whose one-line message the tools print. See ``docs/explanation/scaling.md``.
"""

from __future__ import annotations

LOCAL = "local"


def require_ray():
    """Import ``ray``, or raise ``ValueError`` telling how to install it."""
    try:
        import ray
    except ImportError:
        raise ValueError('Ray is not installed; install the optional extra: pip install -e ".[ray]"') from None
    return ray


def check_address(address: str | None) -> None:
    """``None``/``"local"``: this machine; ``"auto"``: the running cluster; ``HOST:PORT`` or ``ray://HOST:PORT``."""
    if address is None or address in (LOCAL, "auto"):
        return
    if not isinstance(address, str) or ":" not in address or address.strip() != address or not address:
        raise ValueError(f"ray address {address!r} is not allowed; give 'local', 'auto', HOST:PORT or ray://HOST:PORT")


def connect(address: str | None = LOCAL):
    """Join (or start) a Ray runtime and return the ``ray`` module.

    An already initialized runtime (a test fixture, a Tune trial, a notebook) is reused as it is.
    ``local`` (or ``None``) follows ``ray.init()``'s own rule: ``RAY_ADDRESS``, else a cluster started
    with ``ray start`` on this machine, else a fresh runtime on this machine's CPUs. ``auto`` insists on
    a running cluster; ``HOST:PORT`` joins that head node.
    """
    check_address(address)
    ray = require_ray()
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": True}
        try:
            ray.init(address=None if address in (None, LOCAL) else address, **kwargs)
        except ConnectionError as e:  # Ray's own is a page of traceback; say what to do in one line
            raise NoRayCluster(address, e) from None
    return ray


class NoRayCluster(ConnectionError):
    """No Ray cluster answered at the address given (``auto`` or ``HOST:PORT``); the message says what to do."""

    def __init__(self, address: str | None, cause: BaseException | None = None):
        self.address = address
        self.reason = str(cause).strip().split(". ")[0].rstrip(".") if cause is not None else ""
        super().__init__(self.line())

    def line(self, local: str = "the address 'local'") -> str:
        """The one-line message; ``local`` is how the caller spells the address that starts Ray here."""
        reason = f" ({self.reason})" if self.reason else ""
        return f"no Ray cluster is running at {self.address}{reason}; {local} starts one on this machine"


def check_fits(n_actors: int, what: str) -> None:
    """Refuse more 1-CPU actors than the cluster has CPUs: Ray would keep them pending forever."""
    cpus = cluster_cpus()
    if n_actors > cpus:
        raise ValueError(f"{what}: {n_actors} Ray actors of 1 CPU each do not fit the cluster's {cpus} CPUs")


def cluster_cpus() -> int:
    """CPUs the connected cluster offers (at least 1)."""
    import ray

    return max(1, int(ray.cluster_resources().get("CPU", 1)))


__all__ = ["LOCAL", "NoRayCluster", "check_address", "check_fits", "cluster_cpus", "connect", "require_ray"]
