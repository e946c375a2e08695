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
           "z1_star_hat", "z1_star", "wall_s")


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


def format_table(summary):
    header = (f"{'controller':<19}{'runs':>5}{'unreach':>8}{'failed':>7}{'converged':>10}"
              f"{'(beta0>0)':>10}{'image px med':>13}{'p95':>8}{'x best med':>11}{'p95':>7}"
              f"{'pose mm med':>12}{'p95':>7}{'t_conv s':>9}{'t_ev s':>7}{'peak v':>7}{'peak w':>7}"
              f"{'Z1* err':>8}")
    lines = [header]
    for s in summary:
        lines.append(
            f"{s['controller']:<19}{s['runs']:>5}{s['unreachable']:>8}{s['failed']:>7}"
            f"{s['converged']:>10.1%}"
            f"{s['converged_beta0_positive']:>10.1%}{s['image_error_median']:>13.3f}"
            f"{s['image_error_p95']:>8.2f}{s['image_ratio_median']:>11.3f}"
            f"{s['image_ratio_p95']:>7.2f}{s['pose_error_mm_median']:>12.2f}"
            f"{s['pose_error_mm_p95']:>7.1f}{s['time_to_converge_median']:>9.2f}"
            f"{s['time_e_v_median']:>7.2f}{s['peak_v_median']:>7.3f}{s['peak_w_median']:>7.3f}"
            f"{s['depth_error_median']:>8.1%}")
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
    return paths + [out / "image_error.png", out / "beta0_vs_success.png"]
