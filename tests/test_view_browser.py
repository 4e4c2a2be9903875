"""The HTML replay in a real headless browser (Debian's chromium): the robot moves on screen.

Marked slow (run with ``make test-slow`` or ``pytest -m slow``); skipped without chromium.
"""

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from doorway.export.replay import replay_from_plan
from doorway.export.static_view import write_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed"),
]


def screenshot(html: Path, t: float, out: Path, size: tuple[int, int] = (1100, 700)) -> np.ndarray:
    """Open ``html`` at time ``t`` [s] in headless chromium; the screenshot as an RGB array."""
    from PIL import Image

    subprocess.run(
        [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=3000",
         f"--screenshot={out}", f"{html.resolve().as_uri()}#t={t}"],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    return np.asarray(Image.open(out).convert("RGB")).astype(int)


def base_centroid(img: np.ndarray) -> np.ndarray:
    """Mean pixel of the Husky's yellow chassis (the only yellow in the scene)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    yellow = (r > 120) & (g > 90) & (b < 70) & (r - g > 15) & (r - g < 90)
    assert yellow.sum() > 50, "the robot is not on screen"
    ys, xs = np.nonzero(yellow)
    return np.array([xs.mean(), ys.mean()])


def test_the_robot_moves_between_two_times_in_the_browser(solved, tmp_path):
    scene, plan = solved("husky/husky-push")
    html = write_html(tmp_path / "view.html", scene, replay_from_plan(plan))
    early = screenshot(html, 2.0, tmp_path / "early.png")
    late = screenshot(html, plan.duration - 6.0, tmp_path / "late.png")
    assert early.std() > 10 and late.std() > 10  # drawn, not a blank page
    moved = np.linalg.norm(base_centroid(late) - base_centroid(early))
    assert moved > 40, f"the robot moved only {moved:.0f} px"
