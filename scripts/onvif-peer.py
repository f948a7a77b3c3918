#!/usr/bin/env python3
"""A virtual ONVIF PTZ camera on loopback for hybridcam's driver tests.

The SOAP stack is PyPI `ipycam`'s (its ONVIF service, SOAP templates, HTTP handler and
WS-Security UsernameToken check), so the driver is tested against an implementation we did not
write. ipycam's own digital PTZ jumps to an absolute target at once; a real camera takes time, so
the PTZ controller here is ipycam's with rate-limited mechanics: every axis moves towards its
target at a constant speed in generic units per second. Positions are computed from the wall
clock, so GetStatus reports where the head is mid-move. ipycam's GetStatus leaves MoveStatus
unfilled (a template placeholder): the driver must judge "settled" from the positions.

Usage: onvif-peer.py [--port 0] [--user U] [--speed 0.5]   (password from $ONVIF_PEER_PASSWORD)
Prints `listening 127.0.0.1:PORT` on stdout once it accepts connections.
"""

import argparse
import os
import sys
import tempfile
import threading
import time
from http.server import ThreadingHTTPServer

from ipycam.config import CameraConfig
from ipycam.http import IPCameraHTTPHandler
from ipycam.onvif import ONVIFService
from ipycam.ptz import PTZController, PTZPreset


class MechanicalPTZ(PTZController):
    """ipycam's PTZ controller with a head that moves at `speed` generic units/s per axis."""

    LIMITS = ((-1.0, 1.0), (-1.0, 1.0), (0.0, 1.0))

    def __init__(self, speed):
        # No movement thread and no preset file: positions are analytic in time.
        self.speed = speed
        self.lock = threading.Lock()
        self.presets = {"home": PTZPreset("home", "Home", 0.0, 0.0, 0.0)}
        self.home = (0.0, 0.0, 0.0)
        self.start = self.home
        self.target = self.home
        self.velocity_mode = None  # (vp, vt, vz) while a ContinuousMove runs
        self.t0 = time.monotonic()

    def _clamp(self, v, axis):
        lo, hi = self.LIMITS[axis]
        return max(lo, min(hi, v))

    def _position(self, now):
        dt = now - self.t0
        if self.velocity_mode is not None:
            return tuple(self._clamp(s + v * self.speed * dt, i)
                         for i, (s, v) in enumerate(zip(self.start, self.velocity_mode)))
        out = []
        for s, t in zip(self.start, self.target):
            step = self.speed * dt
            out.append(t if abs(t - s) <= step else s + step * (1 if t > s else -1))
        return tuple(out)

    def _retarget(self, target=None, velocity=None):
        now = time.monotonic()
        self.start = self._position(now)
        self.t0 = now
        self.velocity_mode = velocity
        self.target = self.start if target is None else tuple(
            self._clamp(v, i) for i, v in enumerate(target))

    def absolute_move(self, pan=None, tilt=None, zoom=None):
        with self.lock:
            cur = self._position(time.monotonic())
            want = [cur[0] if pan is None else pan, cur[1] if tilt is None else tilt,
                    cur[2] if zoom is None else zoom]
            self._retarget(target=want)

    def relative_move(self, pan_delta=0.0, tilt_delta=0.0, zoom_delta=0.0):
        with self.lock:
            cur = self._position(time.monotonic())
            self._retarget(target=(cur[0] + pan_delta, cur[1] + tilt_delta, cur[2] + zoom_delta))

    def continuous_move(self, pan_speed=0.0, tilt_speed=0.0, zoom_speed=0.0):
        with self.lock:
            self._retarget(velocity=(pan_speed, tilt_speed, zoom_speed))

    def stop_movement(self, pan_tilt=True, zoom=True):
        with self.lock:
            self._retarget(target=None)

    def goto_home(self):
        self.absolute_move(*self.home)

    def goto_preset(self, token):
        p = self.presets.get(token)
        if p is None:
            return False
        self.absolute_move(p.pan, p.tilt, p.zoom)
        return True

    def set_preset(self, token, name):
        with self.lock:
            pan, tilt, zoom = self._position(time.monotonic())
            self.presets[token] = PTZPreset(token, name, pan, tilt, zoom)
        return token

    def get_status(self):
        with self.lock:
            now = time.monotonic()
            pan, tilt, zoom = self._position(now)
            moving = self._position(now + 1e-3) != (pan, tilt, zoom)
        return {"pan": pan, "tilt": tilt, "zoom": zoom, "moving": moving}

    def get_presets(self):
        with self.lock:
            return dict(self.presets)

    def stop(self):
        pass


class Camera:
    """The one attribute ipycam's HTTP handler needs from its camera."""

    def __init__(self, onvif):
        self.onvif = onvif


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--user", default="")
    ap.add_argument("--speed", type=float, default=0.5, help="generic units per second, every axis")
    ap.add_argument("--workdir", help="directory to run in (ipycam may write files to the cwd); "
                    "default: a new temporary one, left behind")
    args = ap.parse_args()
    os.chdir(args.workdir or tempfile.mkdtemp(prefix="onvif-peer-"))
    server = ThreadingHTTPServer(("127.0.0.1", args.port), IPCameraHTTPHandler)
    port = server.server_address[1]
    config = CameraConfig(local_ip="127.0.0.1", onvif_port=port, username=args.user,
                          password=os.environ.get("ONVIF_PEER_PASSWORD", ""))
    IPCameraHTTPHandler.camera = Camera(ONVIFService(config, MechanicalPTZ(args.speed)))
    print(f"listening 127.0.0.1:{port}", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
