"""Checks .glb meshes with trimesh (an external reader): per file, one JSON line with whether
its merged mesh is watertight (every edge in exactly two faces) and winding-consistent, its
Euler characteristic and face count. Used by tests/integration/meshes.rs.

    .venv-test/bin/python scripts/tests/check_watertight.py a.glb b.glb ...
"""
import json
import sys

import trimesh


def main() -> None:
    for path in sys.argv[1:]:
        scene = trimesh.load(path, force="scene")
        for name, geometry in scene.geometry.items():
            # Positions and faces only (per-corner normals would keep vertices apart), merged.
            mesh = trimesh.Trimesh(vertices=geometry.vertices, faces=geometry.faces, process=True)
            print(json.dumps({"file": path, "geometry": name, "faces": int(len(mesh.faces)),
                              "watertight": bool(mesh.is_watertight),
                              "winding_consistent": bool(mesh.is_winding_consistent),
                              "euler": int(mesh.euler_number)}))


if __name__ == "__main__":
    main()
