"""A screenshot of the real Rerun web viewer showing a recording, in headless Chromium.

    python experiments/viewer_screenshot.py [--out docs/viewer.png] [--rrd PATH]

Without ``--rrd`` it records ``python -m ddmr_mj.run eight --perturb`` (seed 0, one lap)
first, and writes beside the picture (``docs/viewer.json``) the PNG's SHA-256 and that
run's figures (:data:`PICTURE_KEYS`): a test re-runs the first command and fails when they
no longer match, i.e. when the README's picture shows another run than its first command.
The recording is served on 127.0.0.1 (``ddmr_mj.outputs.viewer.serve``) and opened with
Playwright driving Debian's ``chromium`` (``apt-get install chromium``; Playwright's own
browser download is not needed) with the WebGL renderer, since WebGPU crashes on the
software rasteriser. The page is screenshotted once the top-down map shows the true path,
or after ``--timeout`` seconds. The browser test (``tests/test_browser.py``) uses
:func:`screenshot` too.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from pathlib import Path

from ddmr_mj.core import exits

if __name__ == "__main__":  # a Ctrl-C during the imports below: one line, exit 130
    exits.quit_on_signal_while_starting()

import numpy as np

from ddmr_mj.core.options import (
    OneLineParser,
    UsageError,
    atomic_write_bytes,
    atomic_write_text,
    check_writable,
)
from ddmr_mj.outputs import recording, viewer

VIEWPORT = (1600, 1000)
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
#: The top-down map's part of the page: the middle column of the top row (the blueprint's
#: column shares 2 : 2 : 1 over the width, row shares 3 : 2 below the top bar).
MAP_REGION = (0.40, 0.80, 0.05, 0.58)  # x0, x1, y0, y1 as fractions of the viewport


#: The run's figures that tie the picture to the first command (its summary.json keys).
PICTURE_KEYS = ("scenario", "model", "identified_chi", "estimator", "seed", "mass_scale",
                "inertia_scale", "wheel_radius_scale", "duration_s", "rms_position_error_m",
                "rms_estimation_error_m", "mean_nees_heading")
#: The command the picture shows (the README's first).
PICTURE_COMMAND = ["eight", "--perturb"]


def picture_run(summary: dict) -> dict:
    """The figures of a run's summary that the picture's sidecar keeps, to 9 digits."""
    return {k: (float(f"{summary[k]:.9g}") if isinstance(summary[k], float) else summary[k])
            for k in PICTURE_KEYS}


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def region(image: np.ndarray, box=MAP_REGION) -> tuple[np.ndarray, int, int]:
    """The pixels of ``image`` (h, w, 3) inside ``box``, and the box's top-left corner."""
    h, w = image.shape[:2]
    x0, x1, y0, y1 = (int(box[0] * w), int(box[1] * w), int(box[2] * h), int(box[3] * h))
    return image[y0:y1, x0:x1], x0, y0


def pixels_near(image: np.ndarray, rgb, tol: int = 40) -> np.ndarray:
    """(k, 2) row, column of the pixels within ``tol`` of the colour ``rgb``."""
    d = np.abs(image[..., :3].astype(int) - np.array(rgb)).max(axis=-1)
    return np.argwhere(d <= tol)


def screenshot(rrd: Path, ready=None, timeout: float = 300.0) -> tuple[bytes, bool]:
    """Serve ``rrd``, open it in headless Chromium, and return a PNG of the page.

    ``ready(image)`` (an (h, w, 3) array) says when the viewer shows what is wanted; the
    page is polled once a second until it does or ``timeout`` passes. Returns the PNG and
    whether ``ready`` was met.
    """
    import io

    from matplotlib.image import imread
    from playwright.sync_api import TimeoutError as ShotTimeout
    from playwright.sync_api import sync_playwright

    exe = chromium()
    if exe is None:
        raise RuntimeError("chromium is not installed (apt-get install chromium)")
    proc, web, grpc = viewer.serve(rrd)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": VIEWPORT[0], "height": VIEWPORT[1]})
            page.goto(viewer.web_viewer_url(web, grpc, webgl=True))
            deadline, ok, png = time.monotonic() + timeout, False, b""
            while time.monotonic() < deadline:
                time.sleep(1.0)
                # One software-rendered screenshot took 13 to 17 s with both cores busy and
                # once over Playwright's default 30 s in CI: each may use what is left of
                # the deadline instead.
                try:
                    png = page.screenshot(timeout=_ms_left(deadline))
                except ShotTimeout:
                    break
                image = (imread(io.BytesIO(png)) * 255).astype(np.uint8)
                if ready is None or ready(image):
                    ok = True
                    time.sleep(2.0)  # let the last chunks land and the frame settle
                    try:
                        png = page.screenshot(timeout=max(_ms_left(deadline), 60_000))
                    except ShotTimeout:
                        pass  # keep the frame that met ``ready``
                    break
            browser.close()
    finally:
        viewer.stop(proc)
    return png, ok


def _ms_left(deadline: float) -> float:
    return max(1000.0 * (deadline - time.monotonic()), 1000.0)


#: The plots' row of the page (the blueprint's 3 : 2 rows below the top bar, less the time
#: panel), as fractions of the viewport's height.
PLOTS_ROWS = (0.64, 0.94)


def view_borders(image: np.ndarray, rows=PLOTS_ROWS) -> list[int]:
    """The columns of ``image`` where one view of the plots' row ends and the next begins:
    a dark line across the whole row (not the page's own edges)."""
    h, w = image.shape[:2]
    band = image[int(rows[0] * h): int(rows[1] * h), :, :3].astype(int)
    dark = (band.max(axis=-1) < 120).mean(axis=0)
    cols = [c for c in np.flatnonzero(dark > 0.95) if 0.02 * w < c < 0.98 * w]
    return [c for i, c in enumerate(cols) if i == 0 or c - cols[i - 1] > 1]


def map_shows_true_path(image: np.ndarray) -> bool:
    inside, _, _ = region(image)
    return len(pixels_near(inside, recording.COLORS["true"])) > 200


def _main(argv: list[str] | None = None) -> None:
    p = OneLineParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("docs/viewer.png"))
    p.add_argument("--rrd", type=Path, default=None,
                   help="recording to show (default: record the eight, seed 0)")
    p.add_argument("--timeout", type=float, default=300.0)
    args = p.parse_args(argv)
    check_writable(args.out)
    if chromium() is None:
        raise UsageError("chromium is not installed: apt-get install chromium")
    rrd = args.rrd
    if rrd is None:
        from ddmr_mj import run as run_cli

        rrd = args.out.with_suffix(".rrd")
        summary_json = args.out.with_suffix(".summary.json")
        code = run_cli.main([*PICTURE_COMMAND, "--rrd", str(rrd), "--quiet",
                             "--summary-json", str(summary_json)])
        if code:
            return code
        summary = json.loads(summary_json.read_text())
        summary_json.unlink()
    try:
        png, ok = screenshot(rrd, map_shows_true_path, args.timeout)
    finally:
        if args.rrd is None:
            rrd.unlink(missing_ok=True)
    if not ok:
        raise UsageError(f"the viewer did not show the map within {args.timeout:g} s")
    atomic_write_bytes(args.out, png)
    print(f"wrote {args.out}")
    if args.rrd is None:
        side = args.out.with_suffix(".json")
        atomic_write_text(side, json.dumps({
            "command": "python -m ddmr_mj.run " + " ".join(PICTURE_COMMAND),
            "png_sha256": hashlib.sha256(png).hexdigest(),
            "run": picture_run(summary)}, indent=2) + "\n")
        print(f"wrote {side}")


def main(argv: list[str] | None = None) -> int:
    return exits.run_main(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
