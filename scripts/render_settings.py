"""Images/s of ``mujoco.Renderer`` on the crane model under four shadow / multisampling settings, one view.

    python scripts/render_settings.py [--width 480] [--height 360] [--frames 30] [--json out.json]

One process: the render model of ``crane_mjx.viz.scene.render_model`` at its reset pose from the wide camera,
``--frames`` timed renders per setting after one untimed. The settings are MuJoCo's defaults (4096-px shadow
map, 4 samples), 1024 px with 4 samples, 1024 px without multisampling (what ``crane_mjx.viz`` uses), no shadows.
"""

from __future__ import annotations

import argparse
import pathlib
import shlex
import sys
import time

from crane_mjx.viz import gl

ROOT = pathlib.Path(__file__).resolve().parents[1]

SETTINGS = (
    ("shadow map 4096 px, 4 samples (MuJoCo's default)", 4096, 4),
    ("shadow map 1024 px, 4 samples", 1024, 4),
    ("shadow map 1024 px, no multisampling (crane_mjx.viz)", 1024, 0),
    ("no shadows, no multisampling", 0, 0),
)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--json", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    backend = gl.prepare()
    import mujoco

    from crane_mjx import files
    from crane_mjx.provenance import environment_info, git_commit
    from crane_mjx.sim.config import EnvConfig
    from crane_mjx.viz import scene

    rows = []
    for name, shadow, samples in SETTINGS:
        model = scene.render_model(EnvConfig().model_path)
        model.vis.quality.shadowsize = shadow
        model.vis.quality.offsamples = samples
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        renderer = gl.open_renderer(model, args.height, args.width, backend)
        if shadow == 0:
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        camera = mujoco.MjvCamera()
        scene.wide_camera(data.xpos[model.body("container").id]).apply(camera)
        try:

            def draw(renderer=renderer, data=data, camera=camera, shadow=shadow):
                renderer.update_scene(data, camera)
                if shadow == 0:
                    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
                return renderer.render()

            draw()
            t = time.perf_counter()
            for _ in range(args.frames):
                draw()
            rate = args.frames / (time.perf_counter() - t)
        finally:
            renderer.close()
        rows.append({"setting": name, "shadow_size": shadow, "samples": samples, "images_per_s": rate})
        print(f"{name:56s} {rate:6.1f} images/s")
    if args.json:
        files.write_json(
            args.json,
            {
                "command": "python scripts/render_settings.py " + shlex.join(sys.argv[1:] if argv is None else argv),
                "width": args.width,
                "height": args.height,
                "frames": args.frames,
                "rows": rows,
                "git_commit": git_commit(),
                "environment": environment_info(),
                "date": time.strftime("%Y-%m-%d", time.gmtime()),
            },
        )
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
