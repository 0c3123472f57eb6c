"""Screenshot of a Rerun recording in the Rerun viewer, for docs/figures/.

    python docs/rerun_screenshot.py RUN.rrd OUT.png [--time 2.0] [--width 1200]

Starts the viewer headless (no window: Rerun renders offscreen, on a GPU or on Mesa's
lavapipe software rasterizer, Debian package ``mesa-vulkan-drivers``), opens the recording
with its default blueprint, moves the time cursor to ``--time`` [s of simulated time],
waits for the data to load, saves the viewer's own screenshot and shrinks it to ``--width``
pixels (a palette PNG, small enough for the repository).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import rerun as rr
from PIL import Image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd")
    parser.add_argument("png")
    parser.add_argument("--time", type=float, default=2.0, help="time cursor [s]")
    parser.add_argument("--width", type=int, default=1200, help="width of the saved PNG [px]")
    parser.add_argument("--wait", type=float, default=20.0, help="seconds to let the viewer load and draw")
    args = parser.parse_args()
    viewer = rr.Viewer.spawn(
        headless=True, hide_welcome_screen=True, extra_args=["--window-size", "1600x900"]
    )
    try:
        viewer.open(str(Path(args.rrd).resolve()))
        time.sleep(args.wait / 2)
        viewer.set_time("time", duration=args.time)
        time.sleep(args.wait / 2)
        with tempfile.TemporaryDirectory() as folder:
            raw = Path(folder) / "raw.png"
            viewer.save_screenshot(str(raw))
            image = Image.open(raw).convert("RGB")
    finally:
        viewer.quit()
    height = round(image.height * args.width / image.width)
    small = image.resize((args.width, height), Image.LANCZOS).quantize(colors=128, method=Image.MEDIANCUT)
    small.save(args.png, optimize=True)
    print(f"wrote {args.png} ({args.width}x{height})")


if __name__ == "__main__":
    main()
