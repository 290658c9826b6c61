"""``mavhexa [options]``: the command line, startup, clean shutdown.

With no options the vehicle runs in real time, sends to 127.0.0.1:14550 (a GCS) and
127.0.0.1:14540 (an API or offboard script), and serves the dashboard on 127.0.0.1:8765. A startup error (a bad URL, a port in use, a
bad config or parameter file) prints one line and exits with status 2. SIGINT and SIGTERM
stop the loop, flush the tlog and print a one-line summary.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

from mavhexa import __version__
from mavhexa.core.autopilot.autopilot import DEFAULT_HOME, Autopilot
from mavhexa.core.autopilot.params import ParamRegistry, Tree
from mavhexa.core.autopilot.params.doc import markdown_table
from mavhexa.core.fleet import grid_homes
from mavhexa.core.link.signing import KEY_LEN, SigningKeyError, parse_key
from mavhexa.core.params import ConfigError
from mavhexa.shell.configfile import load_tree
from mavhexa.shell.paramfile import ParamStore, apply_file, remove_stale_temps
from mavhexa.shell.runtime import Runtime, SimControl
from mavhexa.shell.tlog import TlogWriter
from mavhexa.shell.udp import LinkError, LinkUrl, UdpLink, parse_url

GCS_PORT, API_PORT, WS_PORT = 14550, 14540, 8765
INSTANCE_PORT_STEP = 10
COUNT_MAX = 250  # vehicles in one process (system ids 1..255 leave room for a GCS's own)


class UsageError(Exception):
    """A bad command line (argparse's own errors are turned into this)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + error
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mavhexa", description="A simulated hexacopter that speaks MAVLink.")
    p.add_argument("--link", action="append", metavar="URL",
                   help="udpout:HOST:PORT or udpin:HOST:PORT, optionally ,trusted (the operator's "
                        "own link: it may set up signing and is obeyed unsigned); repeatable; "
                        f"replaces the defaults (udpout:127.0.0.1:{GCS_PORT} and "
                        f"udpout:127.0.0.1:{API_PORT})")
    p.add_argument("--speedup", default="1", metavar="X|max",
                   help="X > 0 times real time, or max (as fast as the CPU allows)")
    p.add_argument("--rate", type=float, metavar="HZ", help="control and physics rate (default 400)")
    p.add_argument("--sysid", type=int, metavar="N", help="MAVLink system id (default 1, or N+1 with --instance)")
    p.add_argument("--instance", type=int, default=0, metavar="N",
                   help="add 10*N to every default port and use sysid N+1")
    p.add_argument("--home", metavar="LAT,LON,ALT_M[,HDG_DEG]", help="home position")
    p.add_argument("--count", type=int, default=1, metavar="N",
                   help=f"N vehicles in one process (1..{COUNT_MAX}), system ids from --sysid on; "
                        f"all send to the GCS port {GCS_PORT}, vehicle i (0-based) also to its "
                        f"API port {API_PORT}+i (PX4's convention); --link replaces both, shared")
    p.add_argument("--spacing", type=float, default=5.0, metavar="M",
                   help="with --count: the homes on a square grid this far apart, north then "
                        "east of --home (default 5 m)")
    p.add_argument("--homes", metavar="FILE",
                   help="with --count: one LAT,LON,ALT_M[,HDG_DEG] line per vehicle")
    p.add_argument("--config", metavar="FILE.toml", help="airframe, gains, disturbances, autopilot settings")
    p.add_argument("--params", metavar="FILE", help="parameter values: loaded at start, saved on every PARAM_SET "
                   "(with --count, a name with {sysid} in it: one file per vehicle)")
    p.add_argument("--log", metavar="FILE.tlog", help="write a telemetry log (tlog)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--model", choices=("full", "paper"), help="plant model (default full)")
    p.add_argument("--no-ws", action="store_true", help="no web dashboard")
    p.add_argument("--ws", metavar="HOST:PORT",
                   help=f"where the dashboard listens (default 127.0.0.1:{WS_PORT}, +10*N with --instance)")
    p.add_argument("--ws-token", metavar="TOKEN",
                   help="the token the dashboard asks for (needed to listen beyond loopback)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing: a file with the 32-byte secret (raw, or 64 hex digits); "
                        "unsigned frames that would change state are refused, ours are signed")
    p.add_argument("--signing-strict", action="store_true",
                   help="with a signing key, refuse unsigned HEARTBEAT and read-only requests too")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--param-table", action="store_true",
                   help="print the parameter table of docs/mavlink.md (Markdown) and exit")
    p.add_argument("--version", action="version", version=f"mavhexa {__version__}")
    return p


def parse_speedup(text: str) -> float:
    if text.strip().lower() == "max":
        return math.inf
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"--speedup {text!r}: expected a number > 0 or max") from None
    if not (value > 0 and math.isfinite(value)):
        raise UsageError(f"--speedup {text!r}: expected a number > 0 or max")
    return value


def parse_home(text: str) -> tuple[float, float, float, float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--home {text!r}: expected LAT,LON,ALT_M[,HDG_DEG]") from None
    if len(values) not in (3, 4) or not all(math.isfinite(v) for v in values):
        raise UsageError(f"--home {text!r}: expected LAT,LON,ALT_M[,HDG_DEG]")
    lat, lon, alt = values[:3]
    hdg = values[3] % 360.0 if len(values) == 4 else 0.0
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0 and -500.0 <= alt <= 10000.0):
        raise UsageError(f"--home {text!r}: latitude -90..90, longitude -180..180, altitude -500..10000 m")
    return lat, lon, alt, hdg


def ws_address(args: argparse.Namespace) -> tuple[str, int] | None:
    """Where the dashboard listens, or None with --no-ws."""
    if args.no_ws:
        return None
    if args.ws is None:
        return "127.0.0.1", WS_PORT + INSTANCE_PORT_STEP * args.instance
    host, sep, port = args.ws.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) < 65536:
        raise UsageError(f"--ws {args.ws!r}: expected HOST:PORT")
    return host.strip("[]") or "127.0.0.1", int(port)


def link_urls(args: argparse.Namespace) -> tuple[list[LinkUrl], list[tuple[int, ...] | None]]:
    """The links, and the vehicles each serves (None: all)."""
    if args.instance < 0 or args.instance > 100:
        raise UsageError("--instance must be 0..100")
    if args.link:
        return [parse_url(text) for text in args.link], [None] * len(args.link)
    step = INSTANCE_PORT_STEP * args.instance
    api = [LinkUrl("udpout", "127.0.0.1", API_PORT + step + i) for i in range(args.count)]
    return ([LinkUrl("udpout", "127.0.0.1", GCS_PORT + step), *api],
            [None, *((i,) for i in range(args.count))])


def swarm_homes(args: argparse.Namespace, home: tuple[float, ...]) -> list[tuple[float, ...]]:
    """Each vehicle's home: --homes' lines, or a square grid of --spacing about --home."""
    if args.homes:
        try:
            with open(args.homes, encoding="utf-8") as fh:
                lines = [ln.strip() for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
        except OSError as exc:
            raise UsageError(f"--homes {args.homes}: {exc.strerror}") from None
        if len(lines) != args.count:
            raise UsageError(f"--homes {args.homes}: {len(lines)} homes for --count {args.count}")
        return [parse_home(line) for line in lines]
    if not (math.isfinite(args.spacing) and 0.0 <= args.spacing <= 1000.0):
        raise UsageError("--spacing must be 0..1000 m")
    return grid_homes(home, args.count, args.spacing)


def load_signing_key(path: str) -> bytes:
    """The secret in a --signing-key file (32 raw bytes or 64 hex digits); SigningKeyError
    (one line) says why not."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(4 * KEY_LEN + 1)
    except OSError as exc:
        raise SigningKeyError(f"--signing-key {path}: {exc.strerror}") from None
    return parse_key(data, f"--signing-key {path}")


def build_tree(args: argparse.Namespace) -> Tree:
    tree = load_tree(args.config) if args.config else Tree()
    sim = tree.config.sim
    if args.rate is not None:
        sim = replace(sim, rate_hz=args.rate)
    if args.model is not None:
        sim = replace(sim, model=args.model)
    return replace(tree, config=replace(tree.config, sim=sim))


@dataclass
class Built:
    """What the command line asks for, built; the sockets are not bound yet."""

    aps: list[Autopilot]
    links: list[UdpLink]
    speedup: float
    tlog: TlogWriter | None = None
    stores: list[ParamStore | None] = field(default_factory=list)  # --params, saved off the loop
    owners: list[tuple[int, ...] | None] = field(default_factory=list)  # the vehicles of each link

    @property
    def ap(self) -> Autopilot:
        """The first vehicle (the dashboard's)."""
        return self.aps[0]


def build(args: argparse.Namespace) -> Built:
    """Everything but the sockets' binding, from the command line; raises on bad input."""
    speedup = parse_speedup(args.speedup)
    home = parse_home(args.home) if args.home else DEFAULT_HOME
    sysid = args.sysid if args.sysid is not None else args.instance + 1
    if not 1 <= sysid <= 255:
        raise UsageError("--sysid must be 1..255")
    if not 1 <= args.count <= COUNT_MAX:
        raise UsageError(f"--count must be 1..{COUNT_MAX}")
    if sysid + args.count - 1 > 255:
        raise UsageError(f"--count {args.count} from --sysid {sysid} needs system ids up to "
                         f"{sysid + args.count - 1}; the last is 255")
    if args.count > 1 and args.params and "{sysid}" not in args.params:
        raise UsageError("--params with --count: the file name needs {sysid} (one file per vehicle)")
    urls, owners = link_urls(args)
    homes = swarm_homes(args, home) if args.count > 1 else [home]
    base = build_tree(args)
    registry = ParamRegistry()
    key = load_signing_key(args.signing_key) if args.signing_key else None
    aps, stores = [], []
    for i in range(args.count):
        tree, store = base, None
        if args.params:
            path = Path(args.params.replace("{sysid}", str(sysid + i)))
            stale = remove_stale_temps(path)
            if stale:
                print(f"mavhexa: {path}: removed {len(stale)} temporary file(s) of an interrupted "
                      "save", file=sys.stderr)
            if path.exists():
                tree, unknown = apply_file(registry, tree, path)
                if unknown:
                    print(f"mavhexa: {path}: ignored unknown parameters: {', '.join(unknown)}",
                          file=sys.stderr)
            elif not path.parent.is_dir():
                raise ConfigError(f"--params {path}: folder {path.parent} does not exist")
            store = ParamStore(path, registry)
        ap = Autopilot(tree, home=homes[i], sysid=sysid + i, seed=args.seed + i,
                       persist=None if store is None else store.save, phase=i)
        ap.signing.set_key(key)
        ap.signing.unsigned_read_only = not args.signing_strict
        aps.append(ap)
        stores.append(store)
    tlog = None
    if args.log:
        try:
            tlog = TlogWriter(args.log)
        except OSError as exc:
            raise ConfigError(f"--log {args.log}: {exc.strerror}") from None
    return Built(aps, [UdpLink(u) for u in urls], speedup, tlog, stores, owners)


async def serve(built: Built, duration_s: float | None = None, ws: tuple[str, int] | None = None,
                ws_token: str | None = None) -> int:
    """Open the links (and the dashboard) and run until a signal or the duration; the exit status."""
    ap, links, speedup, tlog = built.ap, built.links, built.speedup, built.tlog

    def close_files() -> None:
        if tlog is not None:
            tlog.close()
            if tlog.fault or tlog.lost_records:
                print(f"mavhexa: {tlog.fault or 'log'}: {tlog.lost_records} records lost, "
                      f"{tlog.pending_bytes} bytes not written", file=sys.stderr)
        for store in built.stores:
            if store is not None and not store.close():
                print(f"mavhexa: the newest parameters could not be saved: {store.fault}",
                      file=sys.stderr)

    def startup_error(what: str, exc: Exception) -> int:
        reason = getattr(exc, "strerror", None) or str(exc)
        print(f"mavhexa: error: {what}: {reason}", file=sys.stderr)
        for link in links:
            link.close()
        close_files()
        return 2

    for link in links:
        try:
            await link.open()
        except (OSError, LinkError) as exc:
            return startup_error(f"cannot open {link.url}", exc)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    runtime = Runtime(built.aps, links, ap.tree.config.sim.rate_hz, speedup, tlog,
                      store=built.stores, owners=built.owners)
    dashboard = None
    if ws is not None:
        from mavhexa.shell.dashboard import Dashboard  # only when asked for: it imports websockets
        try:
            dashboard = Dashboard(SimControl(runtime), ws[0], ws[1], ws_token)
            await dashboard.start()
        except (OSError, ValueError) as exc:
            return startup_error(f"dashboard on {ws[0]}:{ws[1]}", exc)
        runtime.on_tick.append(dashboard.publish)
    names = ", ".join(f"{link.url} (local {link.local[0]}:{link.local[1]})" for link in links)
    pace = "max" if math.isinf(speedup) else f"{speedup:g}x"
    signing = ""
    if ap.signing.active:
        signing = ", signed (strict)" if not ap.signing.unsigned_read_only else ", signed"
    ids = f"sysid {ap.sysid}" if len(built.aps) == 1 else f"{len(built.aps)} vehicles, sysid {ap.sysid}..{built.aps[-1].sysid}"
    print(f"mavhexa {__version__}: {ids}, {ap.tree.config.sim.rate_hz:g} Hz, speed-up {pace}"
          f"{signing}, links {names}", file=sys.stderr, flush=True)
    if dashboard is not None:
        print(f"mavhexa: dashboard {dashboard.url}", file=sys.stderr, flush=True)
    try:
        await runtime.run(stop, duration_s)
    finally:
        if dashboard is not None:
            await dashboard.stop()
        for link in links:
            link.close()
        close_files()
        print("mavhexa: stopped: " + runtime.stats.summary(runtime.codec_stats(), ap.time_s, links),
              file=sys.stderr, flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if args.param_table:
            print(markdown_table(), end="")
            return 0
        ws = ws_address(args)
        built = build(args)
    except (UsageError, ConfigError, LinkError, ValueError) as exc:
        print(f"mavhexa: error: {exc}", file=sys.stderr)
        return 2
    try:
        return asyncio.run(serve(built, args.duration, ws, args.ws_token))
    except KeyboardInterrupt:  # a second Ctrl-C during shutdown
        return 130
