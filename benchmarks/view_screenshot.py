"""Screenshot of the HTML replay of a simulated run, as in the README (needs Debian's chromium).

    python benchmarks/view_screenshot.py [--scene examples/husky/husky-push.toml] [--t 12]
        [-o docs/images/view-husky-push.png]

Simulates the scene (no video), writes the run's ``view.html`` with ``doorway view --export``
and lets headless chromium draw it at time ``--t``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from doorway.cli import main as doorway

ROOT = Path(__file__).resolve().parents[1]


def screenshot(html: Path, t: float, out: Path, size: tuple[int, int] = (1100, 700)) -> None:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        sys.exit("chromium is not installed (apt-get install chromium)")
    subprocess.run(
        [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=3000",
         f"--screenshot={out}", f"{html.resolve().as_uri()}#t={t}"],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip


def run() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", type=Path, default=ROOT / "examples/husky/husky-push.toml")
    p.add_argument("--t", type=float, default=12.0, help="time of the screenshot [s]")
    p.add_argument("-o", "--output", type=Path, default=ROOT / "docs/images/view-husky-push.png")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        code = doorway(["simulate", str(args.scene), "-o", str(run_dir), "--no-video", "-q"])
        if code != 0:
            return code
        html = run_dir / "view.html"
        doorway(["view", str(run_dir), "--export", str(html), "-q"])
        args.output.parent.mkdir(parents=True, exist_ok=True)
        screenshot(html, args.t, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(run())
