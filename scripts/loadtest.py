#!/usr/bin/env python3
"""Load test of a running `hybridcam serve` from a second process on loopback (stdlib only).

Phase 1 (baseline): samples the omni loop's fps from /api/status with no load.
Phase 2 (load): N concurrent MJPEG viewers (half omni, half PTZ) + R API requests/s (GET status,
tracks, metrics, classifications; POST target) for S seconds, fps sampled every second.
Reports fps with and without load, request failures, frames received per viewer and the server's
RSS before/after (from /proc/PID/status).

  scripts/loadtest.py --url http://127.0.0.1:8080 --pid $(pgrep -n hybridcam) \
      --viewers 50 --rps 200 --seconds 30
"""
import argparse, http.client, json, statistics, threading, time, urllib.parse


def rss_kb(pid):
    if not pid:
        return None
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])


def get_json(host, port, path, token):
    c = http.client.HTTPConnection(host, port, timeout=10)
    c.request("GET", path, headers={"Authorization": f"Bearer {token}"} if token else {})
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, json.loads(body)


def sample_fps(host, port, token, seconds, out):
    end = time.time() + seconds
    while time.time() < end:
        try:
            _, s = get_json(host, port, "/api/status", token)
            out.append((s["omni"]["health"]["fps"], s["ptz"]["health"]["fps"], s["omni"]["health"]["dropped_frames"]))
        except Exception as e:  # noqa: BLE001 - a failed sample is reported, not fatal
            out.append((None, None, str(e)))
        time.sleep(1.0)


def viewer(host, port, path, token, stop, stats, i):
    frames = bytes_ = 0
    try:
        c = http.client.HTTPConnection(host, port, timeout=10)
        c.request("GET", path, headers={"Authorization": f"Bearer {token}"} if token else {})
        r = c.getresponse()
        if r.status != 200:
            stats[i] = ("fail", r.status)
            return
        while not stop.is_set():
            chunk = r.read1(65536)
            if not chunk:
                break
            bytes_ += len(chunk)
            frames += chunk.count(b"--hybridcamframe")
        c.close()
        stats[i] = ("ok", frames, bytes_)
    except Exception as e:  # noqa: BLE001
        stats[i] = ("fail", str(e))


def api_worker(host, port, token, rate, stop, results, lock):
    paths = [("GET", "/api/status", None), ("GET", "/api/tracks", None), ("GET", "/metrics", None),
             ("GET", "/api/classifications", None), ("POST", "/api/target", '{"class": "car"}')]
    c = http.client.HTTPConnection(host, port, timeout=10)
    k, t_next = 0, time.time()
    ok = fail = 0
    lat = []
    while not stop.is_set():
        method, path, body = paths[k % len(paths)]
        k += 1
        headers = {"Content-Type": "application/json"}
        if token:
            headers["Authorization"] = f"Bearer {token}"
        t0 = time.time()
        try:
            c.request(method, path, body=body, headers=headers)
            r = c.getresponse()
            r.read()
            if 200 <= r.status < 300:
                ok += 1
            else:
                fail += 1
        except Exception:  # noqa: BLE001
            fail += 1
            c.close()
            c = http.client.HTTPConnection(host, port, timeout=10)
        lat.append(time.time() - t0)
        t_next += 1.0 / rate
        time.sleep(max(0.0, t_next - time.time()))
    with lock:
        results["ok"] += ok
        results["fail"] += fail
        results["lat"].extend(lat)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--token")
    ap.add_argument("--pid", type=int)
    ap.add_argument("--viewers", type=int, default=50)
    ap.add_argument("--rps", type=float, default=200)
    ap.add_argument("--seconds", type=float, default=30)
    ap.add_argument("--baseline", type=float, default=10)
    ap.add_argument("--api-threads", type=int, default=8)
    a = ap.parse_args()
    u = urllib.parse.urlparse(a.url)
    host, port = u.hostname, u.port or 80

    rss0 = rss_kb(a.pid)
    base = []
    sample_fps(host, port, a.token, a.baseline, base)

    stop = threading.Event()
    stats = [None] * a.viewers
    views = [threading.Thread(target=viewer, args=(host, port, "/stream/omni.mjpg" if i % 2 == 0 else "/stream/ptz.mjpg",
                                                    a.token, stop, stats, i), daemon=True) for i in range(a.viewers)]
    results, lock = {"ok": 0, "fail": 0, "lat": []}, threading.Lock()
    apis = [threading.Thread(target=api_worker, args=(host, port, a.token, a.rps / a.api_threads, stop, results, lock), daemon=True)
            for _ in range(a.api_threads)]
    for t in views + apis:
        t.start()
    loaded = []
    sample_fps(host, port, a.token, a.seconds, loaded)
    rss_loaded = rss_kb(a.pid)
    stop.set()
    for t in apis + views:
        t.join(15)
    time.sleep(2)
    rss1 = rss_kb(a.pid)

    def fps(samples, idx):
        v = [s[idx] for s in samples[2:] if isinstance(s[idx], (int, float))]
        return round(statistics.mean(v), 2) if v else None

    ok_views = [s for s in stats if s and s[0] == "ok"]
    report = {
        "viewers": a.viewers, "api_rps_target": a.rps, "seconds": a.seconds,
        "omni_fps_without_load": fps(base, 0), "omni_fps_with_load": fps(loaded, 0),
        "ptz_fps_without_load": fps(base, 1), "ptz_fps_with_load": fps(loaded, 1),
        "omni_dropped_frames_before_after": [base[-1][2] if base else None, loaded[-1][2] if loaded else None],
        "api_requests_ok": results["ok"], "api_requests_failed": results["fail"],
        "api_rps_achieved": round(results["ok"] / a.seconds, 1),
        "api_latency_ms_p50_p99": [round(1e3 * statistics.quantiles(results["lat"], n=100)[i], 2) for i in (49, 98)] if len(results["lat"]) > 100 else None,
        "viewers_ok": len(ok_views), "viewers_failed": a.viewers - len(ok_views),
        "frames_per_viewer_min_mean": [min(s[1] for s in ok_views), round(statistics.mean(s[1] for s in ok_views), 1)] if ok_views else None,
        "stream_MB_total": round(sum(s[2] for s in ok_views) / 1e6, 1),
        "rss_kb_before_during_after": [rss0, rss_loaded, rss1],
    }
    print(json.dumps(report, indent=2))
    return 0 if report["api_requests_failed"] == 0 and report["viewers_failed"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
