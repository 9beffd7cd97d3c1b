"""Rewrites a `msos synth` split in the layout of the NOCS release (CAMERA25 or REAL275), as the
release and the community's preprocessing (NOCS, SPD) lay it out, for the tests of reading and
training on those layouts (tests/integration/nocs_layouts.rs, scripts/tests/release_layouts_e2e.sh).

Written from the release's conventions (docs/architecture.md §4), independently of msos's
readers, with the standard library only:

CAMERA25 (DATA/...):
  CAMERA/<split>/<scene>/<frame>_{color,coord,mask}.png, <frame>_meta.txt (4 fields)
  camera_full_depths/<split>/<scene>/<frame>_composed.png   (uint16 mm, the synth depth)
  gts/<split>/results_<split>_<scene>_<frame>.json           (the converted results_*.pkl)
  obj_models/<split>/<synset>/<model>/model.obj              (unit diagonal; the coord maps'
                                                              z is the model's -z: z negated,
                                                              faces turned to stay outward)
REAL275 (DATA/...):
  Real/<split>/scene_<k+1>/<frame>_{color,coord,depth,mask}.png, <frame>_meta.txt (3 fields)
  gts/real_<split>/results_real_<split>_scene_<k+1>_<frame>.json
  obj_models/real_<split>/<model>.obj                         (metric: the NOCS mesh times
                                                              --real-diagonal metres)
  obj_models/real_<split>/<model>.txt                         (its box extents, metres)

    python3 scripts/tests/synth_to_nocs_release.py SYNTH_ROOT SPLIT DATA --layout camera25|real275
"""
import argparse
import json
import shutil
from pathlib import Path


def read_obj(path: Path):
    vertices, faces = [], []
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            vertices.append([float(v) for v in parts[1:4]])
        elif parts[0] == "f":
            faces.append([int(c.split("/")[0]) for c in parts[1:]])
    return vertices, faces


def write_obj(path: Path, vertices, faces):
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["# written by scripts/tests/synth_to_nocs_release.py"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(i) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")


def converted_gt(ours: dict) -> dict:
    records = ours["instances"]
    return {
        "gt_class_ids": [r["class_id"] for r in records],
        "gt_RTs": [r["RT"] for r in records],
        "gt_scales": [r["scales"] for r in records],
        "gt_handle_visibility": [r["handle_visibility"] for r in records],
        "gt_instance_ids": [r["instance_id"] for r in records],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("synth", type=Path)
    ap.add_argument("split")
    ap.add_argument("data", type=Path)
    ap.add_argument("--layout", choices=["camera25", "real275"], required=True)
    ap.add_argument("--real-diagonal", type=float, default=0.25, help="REAL275: the metric box diagonal of every mesh (m)")
    args = ap.parse_args()
    split_dir = args.synth / args.split
    scenes = sorted(p.name for p in split_dir.iterdir() if p.is_dir())
    written_models = set()
    frames = 0
    for k, scene in enumerate(scenes):
        for meta_path in sorted((split_dir / scene).glob("*_meta.txt")):
            frame = meta_path.name[: -len("_meta.txt")]
            src = lambda suffix: split_dir / scene / f"{frame}_{suffix}"  # noqa: E731
            ours = json.loads((args.synth / "gts" / args.split / f"{scene}_{frame}.json").read_text())
            meta = [line.split() for line in meta_path.read_text().splitlines() if line.split()]
            if args.layout == "camera25":
                out_scene = args.data / "CAMERA" / args.split / scene
                gt_path = args.data / "gts" / args.split / f"results_{args.split}_{scene}_{frame}.json"
                out_scene.mkdir(parents=True, exist_ok=True)
                for suffix in ["color.png", "coord.png", "mask.png", "meta.txt"]:
                    shutil.copy(src(suffix), out_scene / f"{frame}_{suffix}")
                composed = args.data / "camera_full_depths" / args.split / scene / f"{frame}_composed.png"
                composed.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(src("depth.png"), composed)
            else:
                out_scene = args.data / "Real" / args.split / f"scene_{k + 1}"
                gt_path = args.data / "gts" / f"real_{args.split}" / f"results_real_{args.split}_scene_{k + 1}_{frame}.json"
                out_scene.mkdir(parents=True, exist_ok=True)
                for suffix in ["color.png", "coord.png", "mask.png", "depth.png"]:
                    shutil.copy(src(suffix), out_scene / f"{frame}_{suffix}")
                (out_scene / f"{frame}_meta.txt").write_text("".join(f"{m[0]} {m[1]} {m[-1]}\n" for m in meta))
            gt_path.parent.mkdir(parents=True, exist_ok=True)
            gt_path.write_text(json.dumps(converted_gt(ours)))
            for m in meta:
                class_id, synset, model = int(m[1]), m[2], m[-1]
                mesh = args.synth / "obj_models" / args.split / f"{model}.obj"
                if class_id == 0 or model in written_models or not mesh.is_file():
                    continue
                written_models.add(model)
                vertices, faces = read_obj(mesh)
                if args.layout == "camera25":
                    flipped = [[x, y, -z] for x, y, z in vertices]
                    turned = [[f[0]] + f[1:][::-1] for f in faces]
                    write_obj(args.data / "obj_models" / args.split / synset / model / "model.obj", flipped, turned)
                else:
                    s = args.real_diagonal
                    metric = [[x * s, y * s, z * s] for x, y, z in vertices]
                    folder = args.data / "obj_models" / f"real_{args.split}"
                    write_obj(folder / f"{model}.obj", metric, faces)
                    extents = [max(v[i] for v in metric) - min(v[i] for v in metric) for i in range(3)]
                    (folder / f"{model}.txt").write_text(" ".join(repr(e) for e in extents) + "\n")
            frames += 1
    print(f"wrote {frames} frames and {len(written_models)} meshes of {args.synth} ({args.split}) as {args.layout} under {args.data}")


if __name__ == "__main__":
    main()
