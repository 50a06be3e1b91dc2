"""Render each HTML report as a person sees it: headless Chromium -> PNG, plus the page sizes.

    .venv/bin/python benchmarks/screenshot_reports.py [--out out/screens] [--no-sweep]
        [--chromium /usr/bin/chromium] [--page NAME=FILE.html ...]

Builds the reports first (evaluation, plan check, sweep, replay, governor; in ``OUT/reports``)
with the installed ``uavcine`` next to this Python, unless pages are given with ``--page``; then
renders each page at 1300 x 3000 px in Debian's ``chromium`` (``apt-get install chromium``),
offline (no network, a fresh profile per page), to ``OUT/<name>.png``. Prints one line per
page: its size (the pages must stay under 1 MB) and the screenshot. Look at the PNGs: the
script checks that a page renders, not that it reads well.

Exit code 0 when every page rendered and is <= 1 MB, 1 otherwise, 2 when Chromium is missing.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

MAX_PAGE_BYTES = 1_000_000
WINDOW = "1300,3000"
ROOT = Path(__file__).resolve().parents[1]
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)


def _uavcine(*args: str) -> None:
    exe = Path(sys.executable).with_name("uavcine")
    # check-plan exits 1 for an infeasible plan: still a report
    code = subprocess.run([str(exe), *args], cwd=ROOT, capture_output=True).returncode
    if code not in (0, 1):
        raise SystemExit(f"uavcine {' '.join(args)} failed with exit code {code}")


def build_reports(out: Path, sweep: bool) -> dict[str, Path]:
    """Run the commands that write the reports; name -> HTML page."""
    pages = {}
    _uavcine("evaluate", "--report", str(out / "evaluation"), "--json", str(out / "eval.json"))
    pages["evaluation"] = out / "evaluation" / "index.html"
    for plan in ("plan-ride.yaml", "plan-synthetic.json"):
        _uavcine("check-plan", f"examples/{plan}", "--out", str(out / plan))
        pages[f"plan-{Path(plan).stem.removeprefix('plan-')}"] = out / plan / "report.html"
    _uavcine(
        "replay",
        "src/uavcine/data/flightlogs/mavic_pro.SRT",
        "--target",
        "examples/replay-subject.gpx",
        "--camera",
        "mavic_pro",
        "--out",
        str(out / "replay"),
    )
    pages["replay"] = out / "replay" / "report.html"
    _uavcine(
        "govern", "--scenario", "canopy", "--synthetic", "2", "--duration", "20",
        "--report", str(out / "governor"),
    )  # fmt: skip
    pages["governor"] = out / "governor" / "report.html"
    if sweep:
        _uavcine(
            "sweep", "examples/sweep-noise.yaml", "--workers", "2", "--out", str(out / "sweep")
        )
        pages["sweep"] = out / "sweep" / "report" / "index.html"  # the sweep writes OUT/report
    return pages


def screenshot(chromium: str, page: Path, png: Path) -> bool:
    """One page to one PNG; True when Chromium wrote it."""
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="uavcine-chromium-") as profile:
        cmd = [
            chromium,
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--screenshot={png}",
            f"--window-size={WINDOW}",
            page.resolve().as_uri(),
        ]
        subprocess.run(cmd, capture_output=True, timeout=120)
    return png.is_file() and png.stat().st_size > 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "screens")
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    parser.add_argument("--no-sweep", action="store_true", help="skip the (slower) Dask sweep")
    parser.add_argument("--page", action="append", default=[], metavar="NAME=FILE.html")
    args = parser.parse_args(argv)
    if not Path(args.chromium).is_file():
        print(f"no Chromium at {args.chromium}: apt-get install chromium", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    if args.page:
        pages = {n: Path(f) for n, f in (p.split("=", 1) for p in args.page)}
    else:
        pages = build_reports(args.out / "reports", sweep=not args.no_sweep)
    ok = True
    for name, page in pages.items():
        size = page.stat().st_size
        png = args.out / f"{name}.png"
        rendered = screenshot(args.chromium, page, png)
        small = size <= MAX_PAGE_BYTES
        ok &= rendered and small
        print(
            f"{name:18} {size / 1e6:6.3f} MB {'' if small else '(> 1 MB) '}"
            f"-> {png if rendered else 'NOT RENDERED'}"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
