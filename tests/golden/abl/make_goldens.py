#!/usr/bin/env python3
"""Makes the ABL golden files from the real bgslibrary (pybgs.AdaptiveBackgroundLearning).

Usage: python3 make_goldens.py [--highway PATH/input.avi]
Needs numpy, opencv-python(-headless) and bgslibrary (module pybgs) installed.

Outputs (next to this script):
  synth_input.png  40 frames of 64x48 grey, stacked vertically (64 x 1920): two moving
                   rectangles, a slow brightness ramp, Gaussian noise, clipped (some 0 and 255)
  synth_masks.png  pybgs AdaptiveBackgroundLearning masks of those frames, stacked the same way
  highway_fnv.txt  for the first 60 frames of CDnet highway (grey by COLOR_BGR2GRAY): frame
                   index, FNV-1a-64 of the grey input, FNV-1a-64 of the pybgs mask, mask count

Each stage runs in its own process: pybgs links the system OpenCV and cv2 bundles another, so
the two are never loaded into one interpreter.
"""
import subprocess
import sys
import os
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
W, H, N = 64, 48, 40
HIGHWAY_FRAMES = 60


def fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def synth_frames():
    import numpy as np
    rng = np.random.default_rng(20240601)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    base = 70.0 + 1.2 * xx + 0.8 * yy + 10.0 * np.sin(xx / 5.0) * np.cos(yy / 7.0)
    frames = []
    for k in range(N):
        f = base + 0.6 * k  # slow illumination ramp
        x0 = 2 + 2 * k  # bright car moving right
        f[10:22, x0:x0 + 14] = 230.0
        y0 = 40 - k  # dark object moving up
        f[max(y0, 0):max(y0 + 6, 0), 44:52] = 20.0
        f[30:34, 5:9] = 255.0 + 20.0  # saturated static patch
        f[0:3, 60:64] = -10.0  # clipped to 0
        f = f + rng.normal(0.0, 3.0, size=f.shape)
        frames.append(np.clip(np.rint(f), 0, 255).astype(np.uint8))
    return np.stack(frames)


def stage_gen(tmp, highway):
    import numpy as np
    import cv2
    np.save(os.path.join(tmp, "synth.npy"), synth_frames())
    if highway:
        cap = cv2.VideoCapture(highway)
        grey = []
        while len(grey) < HIGHWAY_FRAMES:
            ok, bgr = cap.read()
            if not ok:
                break
            grey.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
        np.save(os.path.join(tmp, "highway.npy"), np.stack(grey))


def stage_bgs(tmp):
    import numpy as np
    import pybgs
    for name in ("synth", "highway"):
        src = os.path.join(tmp, name + ".npy")
        if not os.path.exists(src):
            continue
        frames = np.load(src)
        algo = pybgs.AdaptiveBackgroundLearning()
        masks = [np.ascontiguousarray(algo.apply(np.ascontiguousarray(f))) for f in frames]
        np.save(os.path.join(tmp, name + "_masks.npy"), np.stack(masks).astype(np.uint8))


def stage_write(tmp):
    import numpy as np
    import cv2
    synth = np.load(os.path.join(tmp, "synth.npy"))
    masks = np.load(os.path.join(tmp, "synth_masks.npy"))
    assert masks.shape == synth.shape, (masks.shape, synth.shape)
    cv2.imwrite(os.path.join(HERE, "synth_input.png"), synth.reshape(N * H, W))
    cv2.imwrite(os.path.join(HERE, "synth_masks.png"), masks.reshape(N * H, W))
    hw = os.path.join(tmp, "highway.npy")
    if os.path.exists(hw):
        frames = np.load(hw)
        hm = np.load(os.path.join(tmp, "highway_masks.npy"))
        with open(os.path.join(HERE, "highway_fnv.txt"), "w") as out:
            out.write("# frame fnv1a64(grey input) fnv1a64(pybgs ABL mask) mask_pixels  "
                      "(CDnet highway, first %d frames, COLOR_BGR2GRAY)\n" % len(frames))
            for i, (f, m) in enumerate(zip(frames, hm)):
                out.write("%d %016x %016x %d\n" % (i, fnv1a64(f.tobytes()), fnv1a64(m.tobytes()),
                                                   int((m != 0).sum())))


def main():
    if len(sys.argv) >= 3 and sys.argv[1] == "--stage":
        stage, tmp = sys.argv[2], sys.argv[3]
        if stage == "gen":
            stage_gen(tmp, sys.argv[4] if len(sys.argv) > 4 else None)
        elif stage == "bgs":
            stage_bgs(tmp)
        else:
            stage_write(tmp)
        return
    highway = None
    if len(sys.argv) >= 3 and sys.argv[1] == "--highway":
        highway = sys.argv[2]
    with tempfile.TemporaryDirectory() as tmp:
        me = os.path.abspath(__file__)
        subprocess.check_call([sys.executable, me, "--stage", "gen", tmp] + ([highway] if highway else []))
        subprocess.check_call([sys.executable, me, "--stage", "bgs", tmp])
        subprocess.check_call([sys.executable, me, "--stage", "write", tmp])


if __name__ == "__main__":
    main()
