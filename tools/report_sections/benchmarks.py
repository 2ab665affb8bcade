"""Report section: the benchmarks of the real-time budget (``helisim bench``)."""

from __future__ import annotations

from tools.report import section

_FRAMES = (("rom_frame_us", "physics frame, ROM"), ("full_frame_us", "physics frame, full rotor"),
           ("loop_frame_us", "loop iteration"), ("io_frame_us", "loop with MAVLink + Rerun"),
           ("query_step_us", "database query + step"), ("jsbsim_frame_us", "JSBSim fdm.run()"))


def _draw_frames(data):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 4.5))
    ax = fig.subplots()
    labels = [label for label, _ in data["rows"]]
    y = range(len(labels))
    for k, (stat, style) in enumerate((("p50", "o"), ("p99", "s"), ("max", "x"))):
        ax.plot([d[stat] for _, d in data["rows"]], [v + 0.2 * (k - 1) for v in y], style, label=stat)
    ax.axvline(data["budget_us"], color="k", lw=0.8, ls="--", label=f"{data['rate_hz']:g} Hz frame")
    ax.set_yticks(list(y), labels)
    ax.invert_yaxis()  # in the order of the table
    ax.set_xscale("log")
    ax.set_xlabel("time per frame [us]")
    ax.grid(True, axis="x", alpha=0.4)
    ax.legend(fontsize=8)
    ax.set_title("frame times")
    fig.tight_layout()
    return fig


@section("benchmarks", "Benchmarks of the real-time budget", order=90,
         inputs={"bench": ("docs/bench_results.json", "helisim bench --json --out docs/bench_results.json")})
def _benchmarks(r) -> str:
    from tools.bench import markdown

    res = r.json("bench")
    rt = r.get("bench", "realtime")
    r.headline("ROM physics frame, median", r.num(r.get("bench", "rom_frame_us.p50"), ".1f", " us"))
    r.headline(f"real time at {r.num(rt['rate_hz'], 'g')} Hz with I/O: overruns",
               f"{rt['overruns']} in {rt['frames']} frames")
    rows = [(label, res[key]) for key, label in _FRAMES if res.get(key)]
    fig = r.figure("frames", _draw_frames,
                   {"rows": [(label, {k: d[k] for k in ("p50", "p99", "max")}) for label, d in rows],
                    "rate_hz": 200.0, "budget_us": 5000.0},
                   "Time per frame of each part of the loop (percentiles of one run)")
    return ("Ratios are medians taken in one run (the machine is shared and noisy); absolute times vary "
            "between runs.\n\n" + markdown(res) + "\n\n" + fig)
