"""Offscreen rendering of MuJoCo frames into a GIF, run as a separate process.

A GL context that cannot be created can abort the whole process (MuJoCo's GLFW backend
does when there is no display), so the renderer never runs in the caller's process:
:func:`projctl.simulation.mujoco_plant.render_gif` starts this file with
``MUJOCO_GL=egl`` and falls back to the matplotlib drawing when it fails.

Usage: python mujoco_render.py DIR   (DIR holds model.xml, frames.npz; writes animation.gif)
"""

import sys
from pathlib import Path


def main(folder: str) -> int:
    import mujoco
    import numpy as np
    from PIL import Image

    root = Path(folder)
    model = mujoco.MjModel.from_xml_path(str(root / "model.xml"))
    data = mujoco.MjData(model)
    spec = np.load(root / "frames.npz")
    qpos = spec["qpos"]
    width, height = int(spec["size"][0]), int(spec["size"][1])
    renderer = mujoco.Renderer(model, height, width)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = spec["lookat"]
    cam.distance, cam.azimuth, cam.elevation = (float(v) for v in spec["view"])
    images = []
    for row in qpos:
        data.qpos[:] = row
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=cam)
        images.append(Image.fromarray(renderer.render().copy()))
    renderer.close()
    images[0].save(root / "animation.gif", save_all=True, append_images=images[1:],
                   duration=int(spec["frame_ms"]), loop=0)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
