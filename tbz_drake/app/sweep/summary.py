"""A sweep's rows summarised: per-controller statistics, the printed table, and the files
(``runs.csv``, ``summary.csv`` and two plots)."""

import csv
from pathlib import Path

import numpy as np

from tbz_drake.app.figures import plt, save_figure

#: Columns of ``runs.csv``.
COLUMNS = ("controller", "trial", "outcome", "reachable", "converged", "status", "reason",
           "beta0", "image_error_px", "best_px", "image_ratio", "pose_error_mm",
           "pose_error_deg", "time_to_converge_s", "time_e_v_s", "peak_w_rad_s", "peak_v_m_s",
           "z1_star_hat", "z1_star", "features_lost_s", "limit_margin_rad",
           "mapper_position_frames", "wall_s")


def summarize(rows, controllers):
    """Per-controller statistics (a list of dicts)."""
    out = []
    for controller in controllers:
        mine = [r for r in rows if r["controller"] == controller]
        unreachable = [r for r in mine if not r.get("reachable", True)]
        mine = [r for r in mine if r.get("reachable", True)]
        ok = [r for r in mine if r.get("outcome") == "ok"]
        conv = [r for r in ok if r["converged"]]
        positive = [r for r in ok if r["beta0"] > 0]

        def stat(key, rows_=ok, q=50):
            values = [r[key] for r in rows_ if np.isfinite(r.get(key, np.nan))]
            return float(np.percentile(values, q)) if values else float("nan")

        out.append({
            "controller": controller, "runs": len(mine), "unreachable": len(unreachable),
            "failed": len(mine) - len(ok),
            "converged": len(conv) / max(len(mine), 1),
            "converged_beta0_positive": (sum(r["converged"] for r in positive)
                                         / max(len(positive), 1)),
            "beta0_positive_runs": len(positive),
            "image_error_median": stat("image_error_px"),
            "image_error_p95": stat("image_error_px", q=95),
            "image_ratio_median": stat("image_ratio"),
            "image_ratio_p95": stat("image_ratio", q=95),
            "pose_error_mm_median": stat("pose_error_mm"),
            "pose_error_mm_p95": stat("pose_error_mm", q=95),
            "time_to_converge_median": stat("time_to_converge_s", conv),
            "time_e_v_median": stat("time_e_v_s", conv),
            "depth_error_median": stat("depth_error", [
                {"depth_error": abs(r["z1_star_hat"] / r["z1_star"] - 1.0)} for r in ok
                if r.get("z1_star_hat") and r.get("z1_star")]),
            "peak_v_median": stat("peak_v_m_s"), "peak_w_median": stat("peak_w_rad_s"),
        })
    return out


#: The columns of :func:`format_table`: header, summary key, width, format.
TABLE_COLUMNS = (("runs", "runs", 5, "d"), ("unreach", "unreachable", 8, "d"),
           ("failed", "failed", 7, "d"), ("converged", "converged", 10, ".1%"),
           ("(beta0>0)", "converged_beta0_positive", 10, ".1%"),
           ("image px med", "image_error_median", 13, ".3f"), ("p95", "image_error_p95", 8, ".2f"),
           ("x best med", "image_ratio_median", 11, ".3f"), ("p95", "image_ratio_p95", 7, ".2f"),
           ("pose mm med", "pose_error_mm_median", 12, ".2f"),
           ("p95", "pose_error_mm_p95", 7, ".1f"),
           ("t_conv s", "time_to_converge_median", 9, ".2f"),
           ("t_ev s", "time_e_v_median", 7, ".2f"), ("peak v", "peak_v_median", 7, ".3f"),
           ("peak w", "peak_w_median", 7, ".3f"), ("Z1* err", "depth_error_median", 8, ".1%"))

#: What a "-" (no value) means in a column, printed under the table when one shows.
NO_VALUE = {
    "image_ratio_median": "x best -: no best to divide by (teach by showing: the teach pose "
                          "reaches 0 px)",
    "time_e_v_median": "t_ev -: |e_v| never fell below 1e-3 (in teach by zooming the best image "
                       "is not where e_v = 0, and a controller that lands there may stay above "
                       "it)",
}


def format_table(summary):
    """The summary as the text table ``tbz-drake sweep`` prints: one row per controller, "-"
    where a value does not exist, and a line under the table for each column with a "-"."""
    name = max([len("controller"), *(len(s["controller"]) for s in summary)]) + 2
    lines = ["controller".ljust(name) + "".join(f"{h:>{w}}" for h, _, w, _ in TABLE_COLUMNS)]
    missing = []
    for s in summary:
        cells = []
        for _, key, width, spec in TABLE_COLUMNS:
            value = s[key]
            if isinstance(value, float) and not np.isfinite(value):
                cells.append(f"{'-':>{width}}")
                if key in NO_VALUE and key not in missing:
                    missing.append(key)
            else:
                cells.append(f"{value:>{width}{spec}}")
        lines.append(s["controller"].ljust(name) + "".join(cells))
    lines += [f"  {NO_VALUE[key]}" for key in missing]
    return "\n".join(lines)


def read_summary(path):
    """The rows of a ``summary.csv``, numbers as numbers (``nan`` where a value does not
    exist); a column that an older sweep did not write is absent from its rows."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    out = []
    for row in rows:
        parsed = {}
        for key, text in row.items():
            try:
                number = float(text)
            except ValueError:
                parsed[key] = text
                continue
            parsed[key] = int(number) if number.is_integer() and key in _COUNTS else number
        out.append(parsed)
    return out


_COUNTS = ("runs", "unreachable", "failed", "beta0_positive_runs")


#: The columns of :func:`markdown_table`: header, and the summary keys of the value and of the
#: one in brackets after it (the 95th percentile, the failures, ...).
MARKDOWN_COLUMNS = (
    ("runs (unreach, failed)", ("runs", "unreachable", "failed")),
    ("converged (beta0>0)", ("converged", "converged_beta0_positive")),
    ("image px, median (p95)", ("image_error_median", "image_error_p95")),
    ("x best, median (p95)", ("image_ratio_median", "image_ratio_p95")),
    ("pose mm, median (p95)", ("pose_error_mm_median", "pose_error_mm_p95")),
    ("t_conv s", ("time_to_converge_median",)), ("t_ev s", ("time_e_v_median",)),
    ("peak v", ("peak_v_median",)), ("peak w", ("peak_w_median",)),
    ("Z1* err", ("depth_error_median",)))


def markdown_table(summary):
    """The summary as a Markdown table: the values of :func:`format_table`, two or three to a
    cell, of the columns it has. The docs show a sweep this way, generated from its
    ``summary.csv`` (a table wraps where a text block would scroll)."""
    specs = {key: spec for _, key, _, spec in TABLE_COLUMNS}

    def cell(s, key):
        value = s[key]
        if isinstance(value, float) and not np.isfinite(value):
            return "-"
        return f"{value:{specs[key]}}"

    columns = [(h, keys) for h, keys in MARKDOWN_COLUMNS if keys[0] in summary[0]]
    lines = ["| controller | " + " | ".join(h for h, _ in columns) + " |",
             "|---|" + "---:|" * len(columns)]
    for s in summary:
        cells = []
        for _, keys in columns:
            rest = [cell(s, k) for k in keys[1:] if k in s]
            cells.append(cell(s, keys[0]) + (f" ({', '.join(rest)})" if rest else ""))
        lines.append(f"| {s['controller']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_outputs(rows, summary, out, teacher=None):
    """``runs.csv``, ``summary.csv`` and two plots in ``out``, their titles naming ``teacher``
    (its label) and the controllers; returns the paths."""
    of = f" ({teacher})" if teacher else ""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "runs.csv", out / "summary.csv"]
    with open(paths[0], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row.get(key, "") for key in COLUMNS})
    with open(paths[1], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)
    controllers = [s["controller"] for s in summary]
    ok = [r for r in rows if r.get("outcome") == "ok"]
    fig, ax = plt.subplots(figsize=(6, 4))
    data = [[max(r["image_error_px"], 1e-6) for r in ok if r["controller"] == c]
            for c in controllers]
    ax.boxplot(data, tick_labels=controllers)
    ax.set_yscale("log")
    ax.set_ylabel("final image error RMS [px]")
    ax.set_title(f"Final image error per controller{of}")
    fig.tight_layout()
    save_figure(fig, out / "image_error.png")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, c in enumerate(controllers):
        mine = [r for r in ok if r["controller"] == c]
        ax.scatter([r["beta0"] for r in mine],
                   [k + (0.15 if r["converged"] else -0.15) for r in mine], s=10,
                   c=["tab:green" if r["converged"] else "tab:red" for r in mine])
    ax.set_yticks(range(len(controllers)), controllers)
    ax.set_xlabel("beta0 (eq. 48)")
    ax.set_title(f"Converged (green, upper) or not (red, lower) against beta0{of}",
                 fontsize=10)
    fig.tight_layout()
    save_figure(fig, out / "beta0_vs_success.png")
    plt.close(fig)
    return [*paths, out / "image_error.png", out / "beta0_vs_success.png"]
