"""docs/extending.md holds: its three files of a new controller, written into the checkout, are
found by the package, and their test passes in a fresh interpreter."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "extending.md"


def test_the_walkthrough_adds_a_controller_in_three_files():
    blocks = re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.S)
    files = {}
    for block in blocks:
        first, _, rest = block.partition("\n")
        assert first.startswith("# "), first
        files[ROOT / first[2:].strip()] = rest.lstrip("\n")
    assert [p.relative_to(ROOT).parts[0] for p in files] == ["tbz_drake", "tbz_drake", "tests"]
    assert not any(p.exists() for p in files)
    try:
        for path, text in files.items():
            path.write_text(text)
        test = next(p for p in files if p.parts[-3] == "tests")
        done = subprocess.run([sys.executable, "-m", "pytest", "-o", "addopts=", "-q", "-p",
                               "no:cacheprovider",
                               str(test)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    finally:
        for path in files:
            path.unlink(missing_ok=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "2 passed" in done.stdout
