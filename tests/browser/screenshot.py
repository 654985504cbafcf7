"""A PNG of report.html's viewer (the picture in docs/REPORTS.md, "Viewer"), from headless Chromium.

    /usr/bin/python3 tests/browser/screenshot.py REPORT.html OUT.png [--frame N] [--width 1100]

Opens the report from file://, turns the error colours on, goes to frame N (default: the frame where
the first prediction's lip distance is farthest from the ground truth's) and captures the viewer's box.
"""
import argparse
import base64
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cdp import Browser  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("report")
    ap.add_argument("out")
    ap.add_argument("--frame", type=int)
    ap.add_argument("--width", type=int, default=1100)
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    a = ap.parse_args()
    with Browser(a.chromium, ["--enable-unsafe-swiftshader", "--use-angle=swiftshader"]) as b:
        page = b.new_page()
        b.send("Emulation.setDeviceMetricsOverride", {"width": a.width + 60, "height": 1000, "deviceScaleFactor": 1,
                                                      "mobile": False}, page)
        b.send("Page.navigate", {"url": "file://" + os.path.abspath(a.report)}, page)
        b.wait_for("window.lipbenchViewer && lipbenchViewer.ready", page, 60)
        s = b.evaluate("lipbenchViewer.meta.sequences[0]", page)
        f = a.frame
        if f is None:
            d = [abs(g - m) for g, m in zip(s["lip_gt"], s["lip_methods"][0])] if s["lip_gt"] else [0]
            f = d.index(max(d))
        b.evaluate("document.querySelector('.lbv-err').click(); lipbenchViewer.seek(%d)" % f, page)
        b.pump(0.5)
        r = json.loads(b.evaluate("(function(){var r=document.getElementById('lbv').getBoundingClientRect();"
                                  "return JSON.stringify([r.left+scrollX,r.top+scrollY,r.width,r.height]);})()", page))
        png = b.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                                                "clip": {"x": r[0], "y": r[1], "width": r[2], "height": r[3], "scale": 1}},
                     page)["data"]
        open(a.out, "wb").write(base64.b64decode(png))
        print("wrote %s (frame %d of %s, %d bytes)" % (a.out, f, s["id"], os.path.getsize(a.out)))


if __name__ == "__main__":
    main()
