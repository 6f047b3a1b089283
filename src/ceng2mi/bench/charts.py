"""The charts of ``ceng2mi bench`` (matplotlib's object API: no pyplot state, no display).

Kept small (about 800x500 pixels, few colours) so that they can be committed under docs/.
"""

import math

from ..imageio import atomic_write

ONE_LEVEL = 1  # "1 level of 8 bits": a pixel off by more than this is wrong

# One colour per method family, one marker per setting, stable across charts.
COLOURS = {"native": "#1f77b4", "ceng2mi": "#d62728", "mitsuba": "#2ca02c"}
MARKERS = "osD^v<>pX*"


def _figure(width=8.0, height=5.0):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=100)


def _save(fig, path):
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100))


def pareto_front(points):
    """The points (x, y) no other point beats on both (smaller is better on both), by x."""
    front, best_y = [], math.inf
    for x, y in sorted(points):
        if y < best_y:
            front.append((x, y))
            best_y = y
    return front


def _colour(method):
    return COLOURS.get(method, "#7f7f7f")


def time_vs_error(path, rows, title):
    """One point per method+setting: the RMS error against the reference (0 for an identical
    image) against the wall time (left: the whole command, start-up included) and against the
    render alone (right: what a warm process pays per image). The Pareto front (no other point
    both faster and closer) is drawn on each."""
    rows = [r for r in rows if r.get("wall_s") is not None and r.get("rmse") is not None]
    fig = _figure(11.5, 4.6)
    ax_wall, ax_render = fig.subplots(1, 2)
    settings = sorted({r["setting"] for r in rows})
    for r in rows:
        marker = MARKERS[settings.index(r["setting"]) % len(MARKERS)]
        label = f"{r['method']} ({r['setting']})"
        for ax, x in ((ax_wall, r["wall_s"]), (ax_render, r.get("kernel_s"))):
            if x:
                ax.scatter([x], [r["rmse"]], color=_colour(r["method"]), marker=marker, s=45,
                           zorder=3, label=label if ax is ax_wall else None)
    for ax, key in ((ax_wall, "wall_s"), (ax_render, "kernel_s")):
        front = pareto_front([(r[key], r["rmse"]) for r in rows if r.get(key)])
        if len(front) > 1:
            ax.step(*zip(*front), where="post", color="k", lw=1, ls="--", zorder=2)
        elif front:
            ax.scatter(*zip(*front), s=160, facecolors="none", edgecolors="k", zorder=2)
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_ylim(bottom=0, top=max([r["rmse"] for r in rows] + [1.0]) * 3)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylabel("RMS error against the native double image\n(0..255 units, symlog)",
                      fontsize=8)
    ax_wall.set_xlabel("wall time of the whole command (s, median, log)", fontsize=8)
    ax_render.set_xlabel("render time alone (s, median, log)", fontsize=8)
    ax_wall.set_title("Pareto front dashed (faster and closer: down and left)", fontsize=8)
    ax_render.set_title("native: its render phase; ceng2mi/Mitsuba: kernel execution",
                        fontsize=8)
    fig.legend(loc="center right", fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.80, 1))
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100))


def stability(path, sweep, rows, xlabel, log_x=True, pass_pct=0.01, breaks="high", vline=None):
    """Each method's error against the swept value: the largest difference (with a dashed line
    at 1 level of 8 bits) and the share of pixels off by more than 1 (with a dashed line at the
    pass threshold); a circle where each method first fails, seen from the safe end."""
    n_series = len({r["label"] for r in rows if r["sweep"] == sweep})
    legend_rows = math.ceil(n_series / 3)
    fig = _figure(10.0, 3.9 + 0.17 * legend_rows)
    ax_max, ax_pct = fig.subplots(1, 2)
    series = {}
    for r in rows:
        if r["sweep"] == sweep and r.get("max_diff") is not None:
            series.setdefault(r["label"], []).append(r)
    # Colour: the scene (series) swept; line style and marker: the method.
    styles = [("-", "o"), ("--", "s"), (":", "^"), ("-.", "v")]
    palette = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
               "#17becf", "#bcbd22"]
    scenes = sorted({r.get("series", "") for pts in series.values() for r in pts})
    methods = sorted({r.get("short", r["label"]) for pts in series.values() for r in pts})
    for label, pts in sorted(series.items()):
        pts.sort(key=lambda r: r["value"])
        xs = [r["value"] for r in pts]
        ls, marker = styles[methods.index(pts[0].get("short", label)) % len(styles)]
        colour = palette[scenes.index(pts[0].get("series", "")) % len(palette)]
        for ax, key in ((ax_max, "max_diff"), (ax_pct, "pct_off_gt1")):
            ax.plot(xs, [r[key] for r in pts], marker=marker, ms=3, lw=1.1, ls=ls,
                    color=colour, label=label, alpha=0.85)
        # Walk from the safe end of the sweep: the first value that fails is its limit.
        walk = pts if breaks == "high" else pts[::-1]
        first = next((r for r in walk if r["pct_off_gt1"] > pass_pct), None)
        if first is not None:
            for ax, key in ((ax_max, "max_diff"), (ax_pct, "pct_off_gt1")):
                ax.scatter([first["value"]], [first[key]], s=110, facecolors="none",
                           edgecolors=colour, lw=1.5, zorder=4)
    ax_max.axhline(ONE_LEVEL, color="k", lw=0.8, ls="--")
    ax_max.text(0.01, ONE_LEVEL, " 1 level of 8 bits", transform=ax_max.get_yaxis_transform(),
                fontsize=7, va="bottom")
    ax_pct.axhline(pass_pct, color="k", lw=0.8, ls="--")
    ax_pct.text(0.01, pass_pct, f" {pass_pct:g} % (pass)", transform=ax_pct.get_yaxis_transform(),
                fontsize=7, va="bottom")
    for ax in (ax_max, ax_pct):
        if log_x:
            ax.set_xscale("log")
        if vline:
            ax.axvline(vline[0], color="0.4", lw=1, ls="-.")
            ax.text(vline[0], 0.98, f" {vline[1]}", transform=ax.get_xaxis_transform(),
                    fontsize=7, va="top", color="0.3")
        ax.set_xlabel(xlabel, fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    ax_max.set_yscale("symlog", linthresh=1)
    ax_max.set_ylim(bottom=0, top=300)
    ax_max.set_ylabel("max difference (0..255, symlog)")
    ax_pct.set_yscale("symlog", linthresh=0.01)
    ax_pct.set_ylim(bottom=0, top=150)
    ax_pct.set_ylabel("pixels off by more than 1 (%, symlog)")
    handles, labels = ax_pct.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=6.5, frameon=False)
    fig.suptitle(f"stability: {sweep} (circles: the first value that fails)", fontsize=10)
    fig.tight_layout(rect=(0, (0.13 * legend_rows + 0.1) / (3.9 + 0.17 * legend_rows), 1, 1))
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100))


def scaling(path, rows, x_key, xlabel, fits=None, title=""):
    """Wall time (and the render alone, where the method reports it) against ``x_key``, log-log,
    one line per method; a second panel with time per primary ray against the same axis and the
    fitted line ``a + b log10(x)`` where ``fits`` gives it."""
    fig = _figure(10.0, 4.2)
    ax_time, ax_ray = fig.subplots(1, 2)
    by_label = {}
    for r in rows:
        if r.get("wall_s") is not None:
            by_label.setdefault(r["label"], []).append(r)
    for label, pts in sorted(by_label.items()):
        pts.sort(key=lambda r: r[x_key])
        xs = [r[x_key] for r in pts]
        colour = _colour(pts[0]["method"])
        ax_time.plot(xs, [r["wall_s"] for r in pts], marker="o", ms=3, color=colour,
                     label=f"{label}: wall")
        if any(r.get("kernel_s") for r in pts):
            kx = [r[x_key] for r in pts if r.get("kernel_s")]
            ax_time.plot(kx, [r["kernel_s"] for r in pts if r.get("kernel_s")], marker="s",
                         ms=3, ls="--", color=colour, label=f"{label}: render only")
        key = "kernel_s" if all(r.get("kernel_s") for r in pts) else "wall_s"
        ax_ray.plot(xs, [1e9 * r[key] / r["pixels"] for r in pts], marker="o", ms=3,
                    color=colour, label=f"{label} ({'render' if key == 'kernel_s' else 'wall'})")
        fit = (fits or {}).get(label)
        if fit:
            fx = [min(xs), max(xs)]
            ax_ray.plot(fx, [fit["a_ns"] + fit["b_ns"] * math.log10(x) for x in fx], ls=":",
                        color=colour, lw=1,
                        label=f"fit {fit['a_ns']:.0f} + {fit['b_ns']:.0f} log10(N) ns")
    ax_time.set_xscale("log")
    ax_time.set_yscale("log")
    ax_time.set_ylabel("time (s, log)")
    ax_ray.set_xscale("log")
    ax_ray.set_ylabel("time per primary ray (ns)")
    for ax in (ax_time, ax_ray):
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6.5, loc="best")
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
