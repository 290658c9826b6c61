"""``python -m ground_tools.robustness [--json] [--full] [--only NAME ...]``: every campaign, one report.

The JSON object has one key per campaign (``fuzz``, ``signing``, ``failsafes``, ``kill9``,
``load``, ``hostile``), each that campaign's figures (or ``{"error": ...}`` if it could not
run), and a ``summary`` with the headline figures: datagrams tried, rejected and crashes; the
flood rate held with its late-tick fraction and ACK p99; each failsafe scenario's outcome;
signing checks tried and refused; kill -9 checks; hostile-peer scenarios run and failed. The
exit status is 1 if anything crashed, a campaign failed to run, or a check came out wrong; it
never depends on timing.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable

from ground_tools.common import tool_parser
from ground_tools.robustness import failsafes, fuzz, hostile, killnine, load, signing

CAMPAIGNS: dict[str, Callable[[bool], object]] = {
    "fuzz": lambda full: fuzz.campaign(full),
    "signing": lambda full: signing.campaign(full),
    "failsafes": lambda full: failsafes.campaign(full),
    "kill9": lambda full: killnine.campaign(full),
    "load": lambda full: load.campaign(full),
    "hostile": lambda full: hostile.campaign(full),
}


def run(full: bool = False, only: list[str] | None = None) -> dict:
    """Run the campaigns (all, or ``only`` these); the report."""
    report: dict = {"size": "full" if full else "ci"}
    t0 = time.monotonic()
    for name, campaign in CAMPAIGNS.items():
        if only and name not in only:
            continue
        start = time.monotonic()
        try:
            report[name] = campaign(full)
        except Exception as exc:  # noqa: BLE001 - a campaign that cannot run is reported, not fatal
            report[name] = {"error": f"{type(exc).__name__}: {exc}",
                            "where": traceback.format_exc(limit=4)}
        report.setdefault("seconds", {})[name] = round(time.monotonic() - start, 1)
    report["elapsed_s"] = round(time.monotonic() - t0, 1)
    report["summary"] = summary(report)
    return report


def summary(report: dict) -> dict:
    """The headline figures of a report, and ``ok``."""
    out: dict = {}
    errors = [name for name in CAMPAIGNS if isinstance(report.get(name), dict) and "error" in report[name]]
    f = report.get("fuzz")
    if isinstance(f, dict) and "error" not in f:
        out.update(datagrams=f["datagrams"], rejected=f["rejected"], crashes=f["crashes"],
                   fuzz_problems=f["problems"])
    s = report.get("signing")
    if isinstance(s, dict) and "error" not in s:
        out.update(signing_tried=s["tried"], signing_refused=s["refused"], signing_failures=s["failures"])
    fs = report.get("failsafes")
    if isinstance(fs, list):
        out["failsafes"] = {r["scenario"]: r["outcome"] for r in fs}
        out["failsafes_not_ok"] = [r["scenario"] for r in fs if not r["ok"]]
    k = report.get("kill9")
    if isinstance(k, dict) and "error" not in k:
        out.update(kill9_param_kills=k["param_kills"], kill9_param_files_valid=k["param_files_valid"],
                   kill9_tlog_ok=k["tlog"]["ok"])
    ld = report.get("load")
    if isinstance(ld, dict) and "error" not in ld:
        longest = ld["flood"]["longest_step"]
        out.update(flood_rate_held_per_s=ld["flood"]["rate_held_per_s"],
                   flood_late_tick_fraction=longest["late_fraction"], flood_ack_p99_ms=longest["ack_p99_ms"],
                   links_ok=ld["many_links"]["ok"])
    hs = report.get("hostile")
    if isinstance(hs, dict) and "error" not in hs:
        out.update(hostile_scenarios=hs["scenarios"], hostile_failures=hs["failures"],
                   hostile_observations=sorted(hs.get("observations", {})))
    wrong = bool(out.get("crashes") or out.get("fuzz_problems") or out.get("signing_failures")
                 or out.get("failsafes_not_ok") or out.get("hostile_failures")
                 or out.get("kill9_param_files_valid", 0) != out.get("kill9_param_kills", 0)
                 or out.get("kill9_tlog_ok") is False)
    out["campaign_errors"] = errors
    out["ok"] = not errors and not wrong
    return out


def text(report: dict) -> str:
    """A short human-readable form of the summary."""
    s = report["summary"]
    lines = [f"robustness ({report['size']} size, {report['elapsed_s']} s): {'ok' if s['ok'] else 'NOT OK'}"]
    if "datagrams" in s:
        lines.append(f"fuzz: {s['datagrams']} datagrams, {s['rejected']} rejected, {s['crashes']} crashes")
    if "signing_tried" in s:
        lines.append(f"signing: {s['signing_tried']} checks, {s['signing_refused']} refused as expected")
    for name, outcome in s.get("failsafes", {}).items():
        lines.append(f"  {name}: {outcome}")
    if "kill9_param_kills" in s:
        lines.append(f"kill -9: {s['kill9_param_files_valid']}/{s['kill9_param_kills']} parameter files "
                     f"whole, tlog {'ok' if s['kill9_tlog_ok'] else 'NOT ok'}")
    if "flood_rate_held_per_s" in s:
        lines.append(f"flood: {s['flood_rate_held_per_s']}/s held, late ticks "
                     f"{s['flood_late_tick_fraction']}, ACK p99 {s['flood_ack_p99_ms']} ms; "
                     f"20 links {'ok' if s['links_ok'] else 'NOT ok'}")
    if "hostile_scenarios" in s:
        failed = s["hostile_failures"]
        lines.append(f"hostile: {s['hostile_scenarios']} scenarios, {len(failed)} failures"
                     + (f" ({', '.join(failed)})" if failed else "")
                     + (f"; observations in {', '.join(s['hostile_observations'])}"
                        if s["hostile_observations"] else ""))
    lines += [f"campaign error: {name}: {report[name]['error']}" for name in s["campaign_errors"]]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = tool_parser("robustness", "Hostile input, signing, failsafes, kill -9, load and hostile-peer "
                                  "campaigns against mavhexa (127.0.0.1 only).", connection=False)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--full", action="store_true",
                   help="the bigger size: 100,000 fuzz datagrams, 20 kills, 30 s of flood at "
                        "20,000/s, 30 s of 400 PARAM_SET/s")
    p.add_argument("--only", nargs="+", choices=sorted(CAMPAIGNS), metavar="NAME",
                   help=f"run only these campaigns ({', '.join(CAMPAIGNS)})")
    args = p.parse_args(argv)
    report = run(args.full, args.only)
    print(json.dumps(report) if args.json else text(report), flush=True)
    return 0 if report["summary"]["ok"] else 1
