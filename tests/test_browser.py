"""The exported page renders in a real browser (issue 7.4): headless Chromium, software WebGL.

Needs Debian's ``chromium`` (``apt-get install chromium``; CI installs it in ``.ci/run``). Without
it the test fails, unless ``HYBRID_GRASP_SKIP_BROWSER=1`` is set.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from hybrid_grasp import decompose, load_scenario
from hybrid_grasp.internal_forces import InternalForceOptimizer, internal_force_map
from hybrid_grasp.problems import load_problem
from hybrid_grasp.visualization import COLORS, export_scene_html

WIDTH, HEIGHT = 800, 600
COMMON_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic", "--hide-scrollbars", f"--window-size={WIDTH},{HEIGHT}",
    "--virtual-time-budget=6000",
]
# Software WebGL: ANGLE on SwiftShader (recent Chromium), then the legacy flag.
GL_FLAGS = [["--use-angle=swiftshader", "--enable-unsafe-swiftshader"], ["--use-gl=swiftshader"]]
TIMEOUT_S = 120


def chromium() -> str:
    found = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists()
                                          else None)
    if found is None:
        if os.environ.get("HYBRID_GRASP_SKIP_BROWSER") == "1":
            pytest.skip("HYBRID_GRASP_SKIP_BROWSER=1 and no chromium")
        pytest.fail("the browser check needs Debian's chromium: `apt-get install -y chromium` "
                    "(or set HYBRID_GRASP_SKIP_BROWSER=1 to skip it)")
    return found


def screenshot(browser: str, page: Path, png: Path, profile: Path, gl_flags: list[str]) -> None:
    """Render ``page`` to ``png``; the whole Chromium process group is killed on a timeout."""
    args = [browser, *COMMON_FLAGS, *gl_flags, f"--user-data-dir={profile}",
            f"--screenshot={png}", page.as_uri()]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True)
    try:
        out, err = process.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        pytest.fail(f"chromium did not finish within {TIMEOUT_S} s")
    assert process.returncode == 0, err.decode(errors="replace")[-2000:]


def hex_rgb(color: int) -> np.ndarray:
    return np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255]) / 255.0


def test_exported_allegro_scene_renders_in_headless_chromium(tmp_path):
    browser = chromium()
    scenario = load_scenario("allegro-envelope")
    grasp = load_problem("allegro-envelope")
    kin = grasp.state(scenario.q0, grasp.object_pose0)
    dec = decompose(kin.J, kin.G_O)
    w_O = scenario.object.h_Or(scenario.object.pose, np.zeros(6), scenario.hand.gravity, "spatial")
    forces = InternalForceOptimizer(scenario.internal_forces).solve(
        kin, grasp.mu, internal_force_map(dec, dec.Lambda_ext, w_O)).f
    page = export_scene_html(grasp, scenario.q0, None, tmp_path / "scene.html",
                             decomposition=dec, forces=forces)
    for k, gl_flags in enumerate(GL_FLAGS):
        png = tmp_path / f"screenshot{k}.png"
        screenshot(browser, page, png, tmp_path / f"profile{k}", gl_flags)
        image = matplotlib.image.imread(png)[:, :, :3]
        assert image.shape[:2] == (HEIGHT, WIDTH)
        # The centre of the canvas (away from the menu bar drawn by the page in the top right):
        # the background is uniform white, so anything else was drawn by WebGL.
        centre = image[HEIGHT // 6 : 5 * HEIGHT // 6, WIDTH // 6 : 5 * WIDTH // 6]
        drawn = np.any(np.abs(centre - 1.0) > 0.08, axis=2).mean()
        obj = np.linalg.norm(centre - hex_rgb(COLORS["object"]), axis=2) < 0.25
        if drawn > 0.05:
            break
    assert np.ptp(centre) > 0.2, "the screenshot is a single colour: WebGL drew nothing"
    assert drawn > 0.05, f"only {drawn:.1%} of the centre is drawn"
    assert obj.mean() > 0.002, "the object (orange box) is not visible"
