"""Replays: a recorded run saved as one self-contained HTML page (``StaticHtml``).

The drawing itself (arm, target, frustums, rays) is the library's
:class:`~tbz_drake.systems.MeshcatOverlay` beside Drake's ``MeshcatVisualizer``.
"""

from pathlib import Path


def write_replay(meshcat, path):
    """Write the meshcat scene and its published recording to ``path`` (one HTML page)."""
    path = Path(path)
    path.write_text(meshcat.StaticHtml())
    return path
