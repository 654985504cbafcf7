"""report.html's interactive viewer in headless Chromium (docs/REPORTS.md, "Viewer").

    /usr/bin/python3 tests/browser/viewer_test.py --lipbench build/bin/lipbench

Makes a tiny synthetic set, fits two baselines (leaderboard: static, ridge), writes a report with
the viewer (report --data), opens it from file:// in headless Chromium through the DevTools
protocol (cdp.py) and checks: no console errors; the frame counter advances when playing; a click
on the lip-distance plot lands on the frame computed here from the click's x and the plot's axis
ticks; the decoded vertices of that frame equal the prediction .npy (numpy) to half the recorded
quantisation step; a screenshot shows a face in every panel, each prediction's differing from the
ground truth's; the error colours change the prediction panels only; without WebGL the panel says
so, and without audio the viewer says it plays silently. Exit 77 (skipped) without Chromium.
"""
import argparse
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cdp import Browser  # noqa: E402

SKIP = 77


def decode_png(data):
    """RGB(A) 8-bit non-interlaced PNG -> (height, width, 3) numpy array. Chromium's screenshots with
    optimizeForSpeed use the filters none and up only, which are decoded a row at a time."""
    import numpy as np
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, width = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and colour in (2, 6) and interlace == 0, (depth, colour, interlace)
            ch = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
    raw = zlib.decompress(idat)
    stride = width * ch
    out = np.zeros((height, stride), dtype=np.int32)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        elif f == 1:
            cur = (np.cumsum(line.reshape(-1, ch), axis=0) & 255).reshape(-1)
        else:  # 3 (average), 4 (Paeth) depend on the decoded pixel to the left: byte by byte (slow)
            cur = np.zeros(stride, dtype=np.int32)
            for i in range(stride):
                a = cur[i - ch] if i >= ch else 0
                b = prev[i]
                c = prev[i - ch] if i >= ch else 0
                if f == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[i] = (line[i] + p) & 255
        out[y] = cur
        prev = cur
    return out.reshape(height, width, ch)[:, :, :3]


def seq_id(tmp):
    return json.load(open(os.path.join(tmp, "lb", "ridge.json")))["sequences"][0]["id"]


def run(cmd, cwd, env=None):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("FAILED: %s\n%s%s" % (" ".join(cmd), r.stdout, r.stderr))
    return r


def check(cond, what):
    if not cond:
        sys.exit("FAILED: " + what)
    print("ok:", what)


def screenshot(b, page):
    import base64
    return decode_png(base64.b64decode(b.send("Page.captureScreenshot", {"format": "png", "optimizeForSpeed": True}, page)["data"]))


def panels(b, page):
    return b.evaluate("JSON.stringify(lipbenchViewer.panels())", page)


def crop(img, r):
    x0, y0 = int(round(r["x"])) + 2, int(round(r["y"])) + 2
    return img[y0:y0 + int(r["height"]) - 4, x0:x0 + int(r["width"]) - 4]


def click(b, page, x, y):
    for kind in ("mousePressed", "mouseReleased"):
        b.send("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}, page)


def centre_of(b, page, selector):
    return json.loads(b.evaluate(
        "(function(){var r=document.querySelector('%s').getBoundingClientRect();"
        "return JSON.stringify([r.left+r.width/2,r.top+r.height/2]);})()" % selector, page))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lipbench", required=True)
    ap.add_argument("--chromium", default=os.environ.get("LIPBENCH_CHROMIUM", "/usr/bin/chromium"))
    ap.add_argument("--keep", help="write the report and screenshot here too")
    a = ap.parse_args()
    if not (os.path.isfile(a.chromium) and os.access(a.chromium, os.X_OK)):
        print("LIPBENCH_TEST_SKIPPED: no Chromium at %s (Debian's chromium; run.sh installs it for the tests)" % a.chromium)
        return SKIP
    import numpy as np
    lipbench = os.path.abspath(a.lipbench)
    tmp = tempfile.mkdtemp(prefix="lipbench-browser-")
    try:
        run([lipbench, "synth", "--preset", "tiny", "--out", "data", "-q"], tmp)
        run([lipbench, "leaderboard", "--data", "data", "--split", "test", "--methods", "static,ridge", "--out", "lb",
             "--quiet"], tmp)
        rep = run([lipbench, "report", "--results", "lb/ridge.json", "lb/static.json", "--data", "data", "--plots", "0",
                   "--out", "rep"], tmp)
        check("note: viewer:" in rep.stderr, "report says what the viewer holds: " + rep.stderr.strip().splitlines()[-1])
        # the same data without its audio, for the page without WebGL
        shutil.copytree(os.path.join(tmp, "data"), os.path.join(tmp, "mute"),
                        ignore=shutil.ignore_patterns("raw_audio_fixed.pkl"))
        mute = run([lipbench, "report", "--results", "lb/ridge.json", "lb/static.json", "--data", "mute", "--plots", "0",
                    "--out", "rep_mute"], tmp)
        check("note: viewer: the data has no audio for %s: it plays silently" % seq_id(tmp) in mute.stderr,
              "without audio, report says the viewer plays silently")
        results = {m: json.load(open(os.path.join(tmp, "lb", m + ".json"))) for m in ("ridge", "static")}
        seq = results["ridge"]["sequences"][0]
        fps = results["ridge"]["pred"]["fps"]
        url = "file://" + os.path.join(tmp, "rep", "report.html")
        with Browser(a.chromium, ["--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--use-gl=angle"]) as b:
            page = b.new_page()
            b.send("Emulation.setDeviceMetricsOverride", {"width": 1400, "height": 1100, "deviceScaleFactor": 1,
                                                          "mobile": False}, page)
            b.send("Page.navigate", {"url": url}, page)
            b.wait_for("window.lipbenchViewer && (lipbenchViewer.ready || lipbenchViewer.error !== '')", page, 40)
            check(b.evaluate("lipbenchViewer.error", page) == "", "the viewer loads from file://")
            check(b.evaluate("lipbenchViewer.webgl && lipbenchViewer.decoded", page), "WebGL drawing, data decoded")
            meta = b.evaluate("lipbenchViewer.meta.sequences[0]", page)
            check(meta["id"] == seq["id"] and meta["names"] == ["ground truth", "ridge_test", "static_test"],
                  "the sequence and the panels: %s %s" % (meta["id"], meta["names"]))
            check(meta["audio"] and b.evaluate("document.querySelector('.lbv-audio').textContent", page) == "",
                  "the sentence's audio is in the page")

            # play: the frame counter advances
            b.evaluate("document.getElementById('lbv').scrollIntoView()", page)
            b.pump(0.2)
            x, y = centre_of(b, page, ".lbv-play")
            click(b, page, x, y)
            b.pump(1.0)
            shown = int(b.evaluate("document.querySelector('.lbv-frame').getAttribute('data-frame')", page))
            check(b.evaluate("lipbenchViewer.playing", page) and shown > 0, "playing advances the frame counter to %d" % shown)
            click(b, page, x, y)
            check(not b.evaluate("lipbenchViewer.playing", page), "the button pauses")

            # seek: a click on the plot lands on the frame of the click's time on the plot's axis
            b.evaluate("document.querySelector('.lbv-plot').scrollIntoView()", page)
            b.pump(0.2)
            ticks = json.loads(b.evaluate(
                "JSON.stringify(Array.from(document.querySelectorAll('.lbv-xtick')).map(function(e){"
                "var r=e.getBoundingClientRect();return [parseFloat(e.getAttribute('data-t')), r.left+r.width/2];}))", page))
            box = json.loads(b.evaluate("(function(){var r=document.querySelector('.lbv-plot svg').getBoundingClientRect();"
                                        "return JSON.stringify([r.top,r.height]);})()", page))
            (t0, x0), (t1, x1) = ticks[0], ticks[-1]
            frames = meta["frames"]
            landed = []
            for share in (0.23, 0.61, 0.87):
                cx = round(x0 + share * (x1 - x0))
                # a pixel whose time is not near the middle between two frames
                while abs((t0 + (cx - x0) * (t1 - t0) / (x1 - x0)) * fps % 1 - 0.5) < 0.2:
                    cx += 1
                want = min(frames - 1, max(0, round((t0 + (cx - x0) * (t1 - t0) / (x1 - x0)) * fps)))
                click(b, page, cx, box[0] + box[1] / 2)
                b.pump(0.1)
                got = int(b.evaluate("document.querySelector('.lbv-frame').getAttribute('data-frame')", page))
                cursor = float(b.evaluate("document.querySelector('.lbv-cursor').getBoundingClientRect().left", page))
                check(got == want, "click at x = %d on the plot goes to frame %d (expected %d from the axis)" % (cx, got, want))
                check(abs(cursor - (x0 + (got / fps - t0) * (x1 - x0) / (t1 - t0))) < 1.5,
                      "the plot marks frame %d at x = %.1f" % (got, cursor))
                landed.append(got)

            # the decoded vertices of that frame are the prediction to the quantisation step
            f = landed[-1]
            step = meta["step"]
            preds = {}
            for k, m in ((1, "ridge"), (2, "static")):
                p = np.load(os.path.join(tmp, results[m]["sequences"][0]["pred_file"])).reshape(-1, meta["vertices"] * 3)
                preds[m] = p
                got = np.array(b.evaluate("lipbenchViewer.vertices(%d, %d)" % (k, f), page))
                err = np.abs(got - p[f]).max()
                check(err <= step / 2 + 1e-7, "%s frame %d decoded within step/2: max |error| %.3g m, step %.3g m" %
                      (m, f, err, step))
            other = np.array(b.evaluate("lipbenchViewer.vertices(1, %d)" % f, page))
            check(np.abs(other - preds["static"][f]).max() > 20 * step, "the tracks are not interchangeable")

            # screenshot: every panel draws a face; each prediction differs from the ground truth
            diff = [abs(g - r) + abs(g - s) for g, r, s in zip(meta["lip_gt"], *meta["lip_methods"])]
            f = int(np.argmax(diff))
            b.evaluate("lipbenchViewer.seek(%d)" % f, page)
            b.evaluate("document.getElementById('lbv').scrollIntoView()", page)
            b.pump(0.3)
            rects = json.loads(panels(b, page))
            img = screenshot(b, page)
            cells = [crop(img, r) for r in rects]
            for name, c in zip(meta["names"], cells):
                ink = float((np.abs(c - 255).max(axis=2) > 40).mean())
                check(0.08 < ink < 0.9, "panel %s draws a face (%.0f %% of its pixels)" % (name, 100 * ink))
            for name, c in zip(meta["names"][1:], cells[1:]):
                moved = int((np.abs(c - cells[0]).max(axis=2) > 40).sum())
                check(moved > 30, "panel %s differs from the ground truth at frame %d (%d pixels)" % (name, f, moved))
            x, y = centre_of(b, page, ".lbv-err")
            click(b, page, x, y)
            b.pump(0.3)
            img2 = screenshot(b, page)
            after = [crop(img2, r) for r in rects]
            check(int((np.abs(after[0] - cells[0]).max(axis=2) > 10).sum()) == 0, "error colours leave the ground truth")
            for name, c0, c1 in zip(meta["names"][1:], cells[1:], after[1:]):
                check(int((np.abs(c1 - c0).max(axis=2) > 40).sum()) > 200, "error colours recolour %s" % name)
            if a.keep:
                os.makedirs(a.keep, exist_ok=True)
                shutil.copy(os.path.join(tmp, "rep", "report.html"), a.keep)
                import base64
                png = b.send("Page.captureScreenshot", {"format": "png"}, page)["data"]
                open(os.path.join(a.keep, "viewer.png"), "wb").write(base64.b64decode(png))
            errors = b.errors(page)
            check(not errors, "no console errors: %s" % errors)

            # no WebGL: the panel says so (and the plot still works); no audio: the viewer says so
            page2 = b.new_page()
            b.send("Page.addScriptToEvaluateOnNewDocument", {"source":
                   "(function(){var g=HTMLCanvasElement.prototype.getContext;HTMLCanvasElement.prototype.getContext="
                   "function(t){return /webgl/.test(t)?null:g.apply(this,arguments);};})();"}, page2)
            b.send("Page.navigate", {"url": "file://" + os.path.join(tmp, "rep_mute", "report.html")}, page2)
            b.wait_for("window.lipbenchViewer && lipbenchViewer.ready", page2, 40)
            msg = b.evaluate("(document.querySelector('.lbv-stage .lbv-msg')||{}).textContent||''", page2)
            check("WebGL is not available" in msg, "without WebGL the panel says: " + msg[:60] + "...")
            check(b.evaluate("document.querySelectorAll('.lbv-plot polyline').length", page2) == 3,
                  "without WebGL the plot is still drawn")
            silent = b.evaluate("document.querySelector('.lbv-audio').textContent", page2)
            check(silent == "No audio for this sentence (the data has no audio for %s): the viewer plays silently." % seq["id"],
                  "without audio the viewer says: " + silent)
            check(not b.errors(page2), "no console errors without WebGL: %s" % b.errors(page2))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
