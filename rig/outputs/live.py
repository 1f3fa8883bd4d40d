"""The live view: a page on 127.0.0.1 that fills in as a scan's points arrive (``rig scan --live``,
``rig live RUN``).

The server reads the store, never the scan's process, so it follows a scan run by another process
as well as its own (SQLite's WAL lets it read while the scan writes). It serves two things:

- ``/``: one self-contained page (no network, no library) that asks for ``/state.json`` once a
  second and draws, on canvases, the goniometric diagram so far (the measured points of the
  C0–C180 and C90–C270 planes, cd against γ) and an isocandela map of every point so far (a Lambert
  equal-area projection of the hemisphere, each point coloured by its intensity), with the run's
  progress and estimated time left, the warm-up gate's state and the run's warnings and faults;
- ``/state.json``: that state (:func:`state`), also for a script.

Intensities are the rig's own (:func:`rig.analysis.intensities`: dark-subtracted, drift-corrected,
at the read-back angles), so what the page shows is what the run will report.
"""

from __future__ import annotations

import json
import math
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from goniorig.errors import RigError

#: how often the page asks for the state (ms)
POLL_MS = 1000


def state(db: str | Path, ref: str = "latest") -> dict:
    """The live state of run ``ref`` (an id, a unique prefix, or "latest") in ``db``: status,
    progress, the estimated rig time left, the gate's last verdict, warnings and faults from the
    event log, and every good point so far as [C, γ, I (cd)]."""
    from goniorig.analysis.reduction import intensities  # deferred: would load colour, corner, …
    from goniorig.scanning.plan import MEASURE  # deferred: would load colour, dynamixel_sdk, …
    from goniorig.store import Store  # deferred: would load numpy

    with Store(str(db), create=False) as st:  # a view that follows the store, as another process fills it
        run_id = st.resolve(ref)
        run = st.run(run_id, check=False)
        points = st.points(run_id)
        gate = st.gate_readings(run_id)
        events = st.events(run_id)
    measured = [p for p in points if p.kind == MEASURE]
    planned = sum(1 for p in run.plan if p["kind"] == MEASURE)
    rows: list[list[float]] = []
    if measured:
        try:
            _, i_cd, _, good, _, _, _ = intensities(run, points, deblurred=False)
            rows = [
                [
                    float(p.c if p.c is not None else p.target_c),
                    float(p.gamma if p.gamma is not None else p.target_gamma),
                    float(i),
                ]
                for p, i in zip(good, i_cd, strict=True)
                if p.kind == MEASURE and math.isfinite(float(i))
            ]
        except (RigError, ValueError, ZeroDivisionError):
            rows = []
    eta = None
    if measured and len(measured) < planned:
        t0 = min(p.t_start for p in measured)
        t1 = max(p.t_end for p in measured)
        if t1 > t0 and len(measured) > 1:
            eta = (planned - len(measured)) * (t1 - t0) / (len(measured) - 1)
    last_gate = gate[-1] if gate else None
    notable = [e for e in events if e["kind"] in ("fault", "retry", "interrupt", "reconnect")]
    return {
        "run_id": run_id,
        "status": run.summary()["status"],
        "luminaire": run.luminaire,
        "points_done": len(measured),
        "points_planned": planned,
        "rig_time_s": run.rig_time_s,
        "eta_rig_s": eta,
        "gate": None
        if last_gate is None
        else {
            "verdict": last_gate.verdict,
            "readings": len(gate),
            "lux": last_gate.lux_mean,
            "spread_pct": last_gate.spread_pct,
        },
        "warnings": [f"{e['kind']}: {e['message']}" for e in notable[-8:]],
        "points": rows,
        "max_cd": max((r[2] for r in rows), default=0.0),
    }


class LiveServer:
    """The live view's HTTP server on ``host`` (127.0.0.1) and ``port`` (0: a free one), serving
    :func:`state` of ``ref`` in ``db``. ``start()`` serves from a thread; ``close()`` stops it and
    joins the thread. Use it as a context manager."""

    def __init__(self, db: str | Path, ref: str = "latest", host: str = "127.0.0.1", port: int = 0):
        if host not in ("127.0.0.1", "localhost", "::1"):
            raise RigError(f"the live view serves on this machine only (127.0.0.1), not {host}")
        self.db, self.ref = str(db), ref
        handler = _handler(self)
        self.httpd = ThreadingHTTPServer((host, port), handler)
        self.httpd.daemon_threads = True
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host}:{port}/"

    def start(self) -> LiveServer:
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="rig-live", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        if self._thread is not None:
            self.httpd.shutdown()
            self._thread.join(timeout=10)
            self._thread = None
        self.httpd.server_close()

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()


def _handler(server: LiveServer):
    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - the http.server API
            if self.path in ("/", "/index.html"):
                self._send(200, "text/html; charset=utf-8", PAGE.encode("utf-8"))
            elif self.path.startswith("/state.json"):
                try:
                    body, code = json.dumps(state(server.db, server.ref)), 200
                except RigError as exc:  # no run yet, or none by that name: the page says so and waits
                    body, code = json.dumps({"error": str(exc)}), 200
                self._send(code, "application/json", body.encode("utf-8"))
            else:
                self._send(404, "text/plain", b"not found")

        def _send(self, code: int, kind: str, body: bytes) -> None:
            self.send_response(code)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args) -> None:  # quiet: the scan's own display owns the terminal
            return

    return Handler


PAGE = (
    """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>goniorig live</title>
<style>
body{font-family:system-ui,sans-serif;margin:1.2em;color:#222}
h1{font-size:1.2em;margin:0 0 .3em} #status{margin:.2em 0 .8em}
.row{display:flex;gap:1.5em;flex-wrap:wrap} canvas{border:1px solid #ccc;background:#fff}
#warnings{color:#a33;font-size:.9em;white-space:pre-wrap} .small{color:#666;font-size:.85em}
progress{width:420px}
</style></head><body data-drawn="0" data-errors="0">
<h1 id="title">goniorig live</h1>
<div id="status">waiting for the run…</div>
<progress id="progress" max="1" value="0"></progress> <span id="eta" class="small"></span>
<div id="gate" class="small"></div>
<div class="row">
<div><div class="small">goniometric diagram so far (cd): C0–C180 solid, C90–C270 dashed; C0, C90 right</div>
<canvas id="polar" width="420" height="420"></canvas></div>
<div><div class="small">isocandela map so far (equal-area, nadir at the centre)</div>
<canvas id="iso" width="420" height="420"></canvas></div>
</div>
<div id="warnings"></div>
<script>
"use strict";
window.__errors = [];  // what went wrong on the page, for a test (and a curious operator's console)
addEventListener("error", e => {
  __errors.push(String(e.message || e.type)); document.body.dataset.errors = __errors.length;
});
const POLL_MS = """
    + str(POLL_MS)
    + """;
let drawn = 0;
function polar(ctx, pts, max) {
  const W = ctx.canvas.width, cx = W / 2, cy = W / 2, R = W * 0.45;
  ctx.clearRect(0, 0, W, W);
  ctx.strokeStyle = "#ddd";
  for (let k = 1; k <= 4; k++) { ctx.beginPath(); ctx.arc(cx, cy, R * k / 4, 0, 2 * Math.PI); ctx.stroke(); }
  if (!(max > 0)) return;
  const planes = [[0, 180, []], [90, 270, []]];
  for (const [c, g, i] of pts) {
    for (const pl of planes) {
      if (Math.abs(c - pl[0]) < 1e-6) pl[2].push([g, i]);
      else if (Math.abs(c - pl[1]) < 1e-6) pl[2].push([-g, i]);
    }
  }
  planes.forEach((pl, n) => {
    const s = pl[2].sort((a, b) => a[0] - b[0]);
    ctx.setLineDash(n ? [6, 4] : []); ctx.strokeStyle = "#000"; ctx.beginPath();
    s.forEach(([g, i], k) => {
      const a = g * Math.PI / 180, r = R * i / max;
      const x = cx + r * Math.sin(a), y = cy + r * Math.cos(a);
      k ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
    });
    ctx.stroke();
  });
  ctx.setLineDash([]);
}
function colour(f) {
  const t = Math.max(0, Math.min(1, f));
  const r = Math.round(255 * Math.min(1, 2 * t)), g = Math.round(200 * (1 - Math.abs(2 * t - 1)));
  return `rgb(${r},${g},${Math.round(255 * Math.max(0, 1 - 2 * t))})`;
}
function iso(ctx, pts, max) {
  const W = ctx.canvas.width, cx = W / 2, cy = W / 2, R = W * 0.45;
  ctx.clearRect(0, 0, W, W);
  ctx.strokeStyle = "#ccc"; ctx.beginPath(); ctx.arc(cx, cy, R, 0, 2 * Math.PI); ctx.stroke();
  if (!(max > 0)) return;
  for (const [c, g, i] of pts) {
    const gg = Math.min(g, 180 - g), r = R * Math.SQRT2 * Math.sin(gg * Math.PI / 360);
    const a = c * Math.PI / 180;
    ctx.fillStyle = colour(i / max);
    ctx.fillRect(cx + r * Math.cos(a) - 3, cy - r * Math.sin(a) - 3, 6, 6);
  }
}
async function tick() {
  try {
    const s = await (await fetch("state.json", {cache: "no-store"})).json();
    if (s.error) { document.getElementById("status").textContent = s.error; return; }
    document.getElementById("title").textContent = `goniorig live: ${s.luminaire || s.run_id}`;
    const minutes = (s.rig_time_s / 60).toFixed(1);
    document.getElementById("status").textContent =
      `run ${s.run_id}: ${s.status}, ${s.points_done}/${s.points_planned} points, ${minutes} min of rig time`;
    const bar = document.getElementById("progress");
    bar.max = Math.max(1, s.points_planned); bar.value = s.points_done;
    document.getElementById("eta").textContent =
      s.eta_rig_s == null ? "" : `about ${(s.eta_rig_s / 60).toFixed(1)} min of rig time left`;
    document.getElementById("gate").textContent = s.gate == null ? "warm-up gate: no reading yet"
      : `warm-up gate: ${s.gate.verdict} after ${s.gate.readings} readings (last ${s.gate.lux.toPrecision(5)} lx` +
        (s.gate.spread_pct == null ? ")" : `, change ${s.gate.spread_pct.toFixed(2)} %)`);
    document.getElementById("warnings").textContent = s.warnings.join("\\n");
    polar(document.getElementById("polar").getContext("2d"), s.points, s.max_cd);
    iso(document.getElementById("iso").getContext("2d"), s.points, s.max_cd);
    drawn = s.points.length;
    document.body.dataset.drawn = String(drawn);
  } catch (e) {
    __errors.push(String(e)); document.body.dataset.errors = __errors.length;
    document.getElementById("status").textContent = `the live view lost the rig: ${e}`;
  }
}
tick();
setInterval(tick, POLL_MS);
</script></body></html>
"""
)
