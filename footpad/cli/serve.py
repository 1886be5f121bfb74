"""``footpad serve URL [URL2]``: a platform (or a pair) as a ROS 2 node over DDS, until Ctrl-C.

Topics under the namespace (default ``/footpad/<side>``): ``joint_states``,
``tip_pose``, ``wrench``, ``/diagnostics`` out; ``force_cmd``,
``effort_cmd`` in; services ``home center enable disable estop
clear_faults`` (std_srvs/Trigger) and the ``command`` topic.  Discovery is
loopback-only unless ``--interface`` / ``--peer`` or the setup file's
``[network]`` section say otherwise.  See docs/network.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from footpad.cli._common import config_option, footpad_errors, load_config

_CONFIG_EFFECT = ("Without URLs, serves the file's platforms (both when it has both); its \\[network] section "
                  "sets interface, peers, domain and the namespace prefix.")


def register(app: typer.Typer) -> None:
    """Add ``footpad serve`` to ``app``."""
    app.command("serve")(serve)


@footpad_errors
def serve(
    urls: Optional[List[str]] = typer.Argument(None, help="Platform URL(s): one, or a left and a right "
                                                           "(sim://right?homed=1, stm32:/dev/footpad-right?side=right)."),
    namespace: Optional[str] = typer.Option(None, "--namespace", "-n",
                                            help="ROS namespace (one platform, default /footpad/<side>) or "
                                                 "prefix (two, default /footpad: /footpad/left, /footpad/right)."),
    domain: Optional[int] = typer.Option(None, "--domain", min=0, max=232, help="DDS domain = ROS_DOMAIN_ID (0)."),
    rate: Optional[float] = typer.Option(None, "--rate", min=1.0, max=10000.0,
                                         help="State publication rate in Hz (default: every device cycle)."),
    interface: Optional[str] = typer.Option(None, "--interface", help="Network interface (default lo)."),
    peer: Optional[List[str]] = typer.Option(None, "--peer", help="Unicast discovery peer (repeatable; "
                                                                   "default 127.0.0.1)."),
    duration: Optional[float] = typer.Option(None, "--duration", min=0.0, help="Stop after this many seconds."),
    lockstep: bool = typer.Option(False, "--lockstep", help="Twins advance only on lockstep_cmd (split demo)."),
    priority: Optional[int] = typer.Option(None, "--priority", min=2, max=99,
                                           help="Opt-in: SCHED_FIFO priority for the device loop (the network "
                                                "process one less); needs root or CAP_SYS_NICE."),
    network_nice: int = typer.Option(5, "--network-nice", min=0, max=19,
                                     help="Nice increment of the network process (no privilege needed): "
                                          "on a busy machine the device loop gets the CPU first."),
    setup_file: Optional[Path] = config_option(_CONFIG_EFFECT),
    foxglove: bool = typer.Option(False, "--foxglove", help="Also serve a Foxglove live view of the served "
                                                            "platforms (WebSocket; docs/foxglove.md)."),
    port: int = typer.Option(8765, "--port", min=0, max=65535, help="Foxglove live view TCP port (0: any free port)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address the Foxglove live view binds (default loopback only)."),
    view_rate: float = typer.Option(50.0, "--view-rate", min=1.0, max=1000.0,
                                    help="Samples per second sent to Foxglove [Hz] (decimated)."),
) -> None:
    """Serve platforms over DDS with ROS 2's conventions until Ctrl-C (exit 130) or --duration.

    With --foxglove the served platforms are also streamed to Foxglove
    (ws://HOST:PORT): the live view's cycle hook only queues a decimated
    sample; encoding runs on its own thread."""
    import contextlib

    import footpad
    from footpad.net import NetworkConfig, ServeOptions, Server
    from footpad.net.server import install_sigterm

    setup = load_config(setup_file)
    net = setup.network if setup is not None and setup.network is not None else None
    if not urls:
        if setup is None or not setup.sides:
            raise typer.BadParameter("give a URL, or --config with platforms", param_hint="URLS")
        urls = [setup.platform(side).url for side in setup.sides]
    if len(urls) > 2:
        raise typer.BadParameter("at most two URLs (a left and a right)", param_hint="URLS")
    base = net.config if net is not None else NetworkConfig()
    config = NetworkConfig(interface=interface or base.interface, peers=tuple(peer) if peer else base.peers,
                           multicast=base.multicast, domain=base.domain if domain is None else domain)
    if namespace is None and net is not None:
        namespace = net.namespace if len(urls) > 1 else f"{net.namespace}/{{side}}"
    install_sigterm()
    plats = []
    try:
        for u in urls:
            plats.append(footpad.open(u))
        if namespace is not None and "{side}" in namespace:
            namespace = namespace.format(side=plats[0].spec.side)
        with contextlib.ExitStack() as views, \
                Server(plats if len(plats) > 1 else plats[0], namespace,
                       options=ServeOptions(rate=rate, lockstep=lockstep, priority=priority,
                                            network_nice=network_nice), network=config) as server:
            if foxglove:
                from footpad.tools.live_view import LiveView

                view = views.enter_context(LiveView(host=host, port=port, rate=view_rate))
                for served in server.platforms:
                    view.add_platform(served)
                typer.echo(f"Foxglove live view: {view.url}", err=True)
            where = "loopback only" if config.loopback else f"interface {config.interface}, peers " \
                    f"{', '.join(config.peers)}"
            for p, ns in zip(server.platforms, server.namespaces):
                typer.echo(f"serving {p.url} as {ns} (domain {config.domain}, {where})", err=True)
            typer.echo("Ctrl-C stops; effort is zero on exit", err=True)
            server.serve_forever(duration)
    finally:
        for p in plats:
            p.close()
