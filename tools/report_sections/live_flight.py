"""Report section: a live flight measured from outside (``helisim bench --soak S [--flood KIND]``): resident
memory over a long soak, overruns under a loopback flood, and the machine's load at the time."""

from __future__ import annotations

from tools.report import section

_RUNS = (
    ("soak", "docs/results/soak.json", "helisim bench --soak S --out docs/results/soak.json"),
    ("quiet", "docs/results/soak_noflood.json",
     "helisim bench --soak 60 --out docs/results/soak_noflood.json"),
    ("garbage", "docs/results/soak_flood_garbage.json",
     "helisim bench --soak 60 --flood garbage --out docs/results/soak_flood_garbage.json"),
    ("valid", "docs/results/soak_flood_valid.json",
     "helisim bench --soak 60 --flood valid --out docs/results/soak_flood_valid.json"),
)


_SLOPE_MIN_S = 600.0
"""[s] The fitted slope of the resident memory is shown for soaks at least this long (a minute's slope,
extrapolated to an hour, is noise)."""


def _flood(r, key) -> str:
    res = r.json(key)
    if not res.get("flood"):
        return "none"
    sent = res.get("flood_sent") or {}
    secs = sent.get("seconds") or 0.0
    if res["flood"] == "garbage":
        return f"garbage, {r.num(sent.get('garbage_bytes', 0) / secs / 1e6 if secs else None, '.2f')} MB/s"
    if res["flood"] == "valid":
        rate = sent.get("valid_messages", 0) / secs if secs else None
        return f"valid from system 77, {r.num(rate, '.0f')} msg/s"
    return res["flood"]


def _ms(v) -> float | None:
    return None if v is None else 1e3 * v


@section("live-flight", "A live flight: soak and flood", order=95,
         inputs={key: (path, cmd) for key, path, cmd in _RUNS})
def _live_flight(r) -> str:
    rows = []
    for key, _, _ in _RUNS:
        res = r.json(key)
        lt, cpu, rss, mc = res["lateness_s"], res["frame_cpu_s"], res["rss_mb"], res["machine"]
        pressure = mc["cpu_pressure_some"]
        rows.append((
            r.num(res["soak_s"], "g"), _flood(r, key), r.num(res["frames"], "d"),
            f"{res['overruns']} ({r.num(100.0 * res['overruns'] / res['frames'], '.1f')} %)",
            r.num(res["overruns_waiting"], "d"), r.num(_ms(lt["p99"]), ".1f"),
            r.num(_ms(res["max_lateness_s"]), ".1f"), r.num(_ms(cpu["p99"]), ".2f"),
            r.num(rss["growth_after_warmup"], ".1f"),
            r.num(rss["slope_mb_per_h"] if res["soak_s"] >= _SLOPE_MIN_S else None, ".1f"),
            r.num(mc["loadavg_1min_mean"], ".1f"),
            r.num(None if pressure is None else 100.0 * pressure, ".0f"),
        ))
    soak = r.json("soak")
    r.headline(f"live flight, {r.num(soak['soak_s'] / 60.0, '.0f')} min soak: resident-memory growth",
               r.num(soak["rss_mb"]["growth_after_warmup"], ".1f", " MB"))
    head = ["soak [s]", "flood", "frames", "overruns", "of which waiting", "lateness p99 [ms]",
            "lateness max [ms]", "frame CPU p99 [ms]", "RSS growth [MB]", "RSS slope [MB/h]",
            "load average (1 min)", "CPU pressure [%]"]
    cores = soak["machine"]["cores"]
    text = (
        "`helisim fly --realtime --mavlink --rerun` at 200 Hz with the ROM and its pilot model holding a "
        "hover, a pymavlink ground station and a live Rerun viewer, measured from outside the flight's "
        "process. *Of which waiting*: overruns whose frame used less CPU than one period (the frame's work "
        "fitted; the time went to waiting for a CPU, or for the interpreter lock held by the receive "
        "thread). *CPU pressure*: the share of the time some task of the machine waited for a CPU "
        f"(`/proc/pressure/cpu`). The machine has {cores} cores; with a load average above that the "
        "overruns measure the machine as much as the simulator: compare each flood with the run without "
        "one taken at the same time.")
    return text + "\n\n" + r.table(head, rows)
