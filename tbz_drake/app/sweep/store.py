"""A sweep's folder as it runs: ``sweep.json`` (what the sweep is) written first, and every
finished trial appended to ``rows.jsonl`` the moment it finishes.

JSON Lines, one row a line, appended, flushed and synced: a sweep killed at any point keeps
every row it finished (a last line cut short by the kill is ignored when read), the file needs
nothing to read, and ``--resume`` runs only the (controller, trial) pairs it lacks. The tables
(``runs.csv``, ``summary.csv``, the plots) are written from the rows at the end, and again when
a sweep is interrupted.
"""

import dataclasses
import json
import os
from pathlib import Path

from tbz_drake.app.sweep.sampling import SweepConfig

MANIFEST = "sweep.json"
ROWS = "rows.jsonl"


class SweepStore:
    """The folder ``out`` of one sweep."""

    def __init__(self, out):
        self.out = Path(out)

    @property
    def manifest_path(self):
        return self.out / MANIFEST

    @property
    def rows_path(self):
        return self.out / ROWS

    def start(self, config, scenario_yaml, provenance):
        """Write ``sweep.json``: the config, the resolved scenario and the provenance. Refuses
        a folder that already holds another sweep's rows (resume it, or choose another)."""
        self.out.mkdir(parents=True, exist_ok=True)
        if self.rows_path.exists() and self.rows_path.stat().st_size:
            raise ValueError(f"{self.out} already holds a sweep's rows; finish it with --resume "
                             f"{self.out}, or choose another --out")
        manifest = {"config": dataclasses.asdict(config), "scenario_yaml": scenario_yaml,
                    "provenance": provenance}
        self.manifest_path.write_text(json.dumps(manifest, indent=1))
        self.rows_path.write_text("")

    def load(self):
        """``(config, scenario_yaml, manifest)`` of a started sweep."""
        if not self.manifest_path.is_file():
            raise ValueError(f"{self.out} holds no sweep to resume (no {MANIFEST})")
        manifest = json.loads(self.manifest_path.read_text())
        config = dict(manifest["config"])
        config["controllers"] = tuple(config["controllers"])
        return SweepConfig(**config), manifest["scenario_yaml"], manifest

    def rows(self):
        """The rows finished so far, in the order they finished (a cut-short last line
        ignored)."""
        if not self.rows_path.exists():
            return []
        out = []
        for line in self.rows_path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # the line a kill cut short
        return out

    def append(self, row):
        """Append one finished row, flushed to disk before returning."""
        with open(self.rows_path, "a") as f:
            f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())


def done_keys(rows):
    """The ``(controller, trial)`` pairs of ``rows``."""
    return {(r["controller"], int(r["trial"])) for r in rows}
