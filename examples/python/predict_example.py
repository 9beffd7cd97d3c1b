# %% [markdown]
# # msos from Python: the example scene
#
# Notebook-style (the `# %%` cells open as a notebook in VS Code or Jupytext); also a plain
# script: `python examples/python/predict_example.py` from the repository root, after
# `pip install .` (python/README.md). It needs only msos and numpy.

# %%
import json
from pathlib import Path

import numpy as np

import msos

scene = Path(__file__).resolve().parents[1] / "scene" if "__file__" in globals() else Path("examples/scene")

# %% [markdown]
# ## Inputs: the image, the camera, and (optionally) detections and one depth per object
#
# Metric sizes follow the focal length, so K must be the camera's. Masks are H x W bool arrays
# (or COCO RLE dicts); without `detections` the shipped detector finds the objects.

# %%
image = msos.read_image(scene / "color.png")  # (480, 640, 3) uint8
k = json.loads((scene / "K.json").read_text())
K = np.array([[k["fx"], 0, k["cx"]], [0, k["fy"], k["cy"]], [0, 0, 1]], dtype=float)
detections = [
    {"category": d["category"], "bbox": d["bbox"], "mask": msos.read_image(scene / d["mask"])[..., 0] > 0}
    for d in json.loads((scene / "detections.json").read_text())["detections"]
]
points = json.loads((scene / "sparse_depth.json").read_text())["points"]  # [{"u", "v", "depth_m"}]

# %% [markdown]
# ## Load once, predict many times

# %%
predictor = msos.Predictor()  # the models inside the package, ONNX Runtime from `onnxruntime`
rgb = predictor.predict(image, K, detections)  # RGB only
rgbod = predictor.predict(image, K, detections, sparse_depth=points)  # RGB-OD

# %%
print(f"{'#':>2} {'class':<7} {'status':<7} {'Z RGB':>7} {'Z RGB-OD':>9}   size RGB-OD (m)")
for a, b in zip(rgb.objects, rgbod.objects):
    if not b.ok:
        print(f"{b.index:>2} {b.class_name:<7} failed  {b.failed_stage}: {b.reason}")
        continue
    size = ", ".join(f"{s:.3f}" for s in b.size_m)
    print(f"{b.index:>2} {b.class_name:<7} {b.status:<7} {a.Z_m:>7.3f} {b.Z_m:>9.3f}   [{size}]")

# %% [markdown]
# ## What an object holds
#
# `RT` is camera_from_object `[[s R, t], [0, 0, 0, 1]]` (OpenCV camera frame, metres), as the
# NOCS benchmark takes it; `vertices` / `faces` are the metric mesh in the camera frame.

# %%
mug = next(o for o in rgbod.objects if o.class_name == "mug")
print("RT =\n", np.array2string(mug.RT, precision=4, suppress_small=True))
print("mesh:", mug.vertices.shape, "vertices,", mug.faces.shape, "faces; depth image:", rgbod.depth_mm.shape, rgbod.depth_mm.dtype)
# e.g. into trimesh: trimesh.Trimesh(mug.vertices, mug.faces).export("mug.ply")

# %% [markdown]
# ## The benchmark on result records (the same numbers as `msos eval`)

# %%
fixture = scene.parents[1] / "tests" / "data" / "eval" / "small.jsonl"
if fixture.is_file():
    metrics = msos.evaluate(fixture, iou="legacy")
    mean = metrics["summary_percent"]["mean"]
    print(f"{metrics['num_images']} images: 3D25 {mean['3D25']:.1f}, 3D50 {mean['3D50']:.1f}, 10deg10cm {mean['10deg10cm']:.1f}")
