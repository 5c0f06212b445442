"""Benchmark: off-screen rendering speed at 640x480, EGL vs OSMesa, same run.

Each backend renders the same synthetic log (the platform moving along the paper
path's first segment, tensions varying, one event) in its own child process, so
both are measured from a fresh OpenGL state. Printed per backend, frames per
second of:

- ``frames``: the frame loop only (mjv_updateScene, tension colours, path geoms,
  mjr_render, overlay, read-back), with this module's default (no MSAA);
- ``mp4``: the same plus H.264 encoding (ffmpeg runs in parallel), what
  ``render_video`` delivers;
- ``frames msaa4``: the baseline, the frame loop with MuJoCo's default 4x
  multisampling.

Start-up (child process, GL context, MjrContext) is not counted; it is printed apart.
Goal: mp4 >= 30 fps on this CPU.

    .venv/bin/python benchmarks/bench_render.py [--seconds 5] [--fps 30]
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mcdpr_sim import mjcf
from mcdpr_sim.render import offscreen as render
from mcdpr_sim.robot import default_robot


def synthetic_log(robot, model, seconds: float) -> render.RenderLog:
    data = mjcf.make_data(model)
    idx = mjcf.model_index(model, robot)
    t = np.linspace(0.0, seconds, int(seconds * 1000) + 1)       # a 1 kHz simulation log
    s = 0.5 - 0.5 * np.cos(np.pi * t / seconds)
    p0, p1 = np.array([0.55, 0.80]), np.array([0.85, 1.10])
    path = p0 + s[:, None] * (p1 - p0)
    qpos = np.tile(data.qpos, (len(t), 1))
    qpos[:, idx.platform_qpos[0]], qpos[:, idx.platform_qpos[1]] = path[:, 0], path[:, 1]
    tau = 10.0 + 30.0 * np.abs(np.sin(np.outer(t, [1.0, 2.0, 3.0, 4.0])))
    return render.RenderLog(t, qpos, tau, mu=5.0 - s, nu=0.2 * s, events=[(seconds / 2, "slack", "cable 3")],
                            planned_path=path[::50])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated duration (s)")
    ap.add_argument("--fps", type=float, default=30.0, help="video frame rate")
    args = ap.parse_args(argv)
    robot = default_robot()
    model = mjcf.build_model(robot)
    log = synthetic_log(robot, model, args.seconds)
    times = log.frame_times(args.fps)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for b in render.BACKENDS:
            why = render.probe_backend(b)
            if why is not None:
                rows[b] = why
                continue
            r = {}
            for name, call in (
                ("frames", lambda: render.render_frames(robot, model, log, times, backend=b, isolate=True)[1]),
                ("mp4", lambda: render.render_video(robot, model, log, Path(tmp) / f"{b}.mp4", fps=args.fps,
                                                    backend=b, isolate=True)),
                ("frames msaa4", lambda: render.render_frames(robot, model, log, times, backend=b, msaa=4,
                                                              isolate=True)[1]),
            ):
                t0 = time.perf_counter()
                res = call()
                wall = time.perf_counter() - t0
                r[name] = (res.frames_per_second, wall - res.render_s)
            rows[b] = r
    print(f"off-screen rendering, {len(times)} frames at 640x480 ({args.seconds:g} s at {args.fps:g} fps), "
          "frames per second (start-up s)")
    cols = ("frames", "mp4", "frames msaa4")
    print(f"{'backend':<8}" + "".join(f"{c:>20}" for c in cols))
    for b, r in rows.items():
        if isinstance(r, str):
            print(f"{b:<8}  unavailable: {r}")
            continue
        print(f"{b:<8}" + "".join(f"{r[c][0]:>12.1f} ({r[c][1]:4.1f} s)" for c in cols))
    ok = [b for b, r in rows.items() if not isinstance(r, str)]
    if len(ok) == 2:
        e, o = rows["egl"]["mp4"][0], rows["osmesa"]["mp4"][0]
        print(f"mp4 fps ratio osmesa / egl: {o / e:.2f}; goal >= 30 fps: "
              + ", ".join(f"{b} {'met' if rows[b]['mp4'][0] >= 30 else 'NOT met'}" for b in ok))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
