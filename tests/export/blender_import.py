"""Run by Blender's Python (the bpy wheel in .venv-blender), never by the test interpreter:
import a tallow USD stage headless and print what Blender holds, as one JSON object.

    python blender_import.py STAGE.usdc FRAME[,FRAME...] [WIDTHxHEIGHT]

Per frame and object: the type; point clouds and meshes their point count, attribute names and
world bounds; volumes their grid names and world bounds; cameras lens, sensor and field of view;
lights their type. Given the render's resolution, each point cloud also reports where its first
points land in the camera's image (0..1 from the bottom left), as Blender frames them. Bounds are
in Blender's world (Z up), as a user sees them. A volume's bounds are those of Blender's own
Volume to Mesh of it (geometry nodes, any density above zero): the object's bound box is
OpenVDB's coarse leaf-node box, 8 voxels a side.
"""

import json
import sys

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

PROJECTED = 200  # points per cloud whose image position is reported


def world_bounds(ob, coords: np.ndarray) -> list | None:
    if len(coords) == 0:
        return None
    m = np.array(ob.matrix_world)
    world = coords @ m[:3, :3].T + m[:3, 3]
    return [world.min(0).tolist(), world.max(0).tolist()]


def positions(data, count: int) -> np.ndarray:
    flat = np.zeros(count * 3, dtype=np.float32)
    data.attributes["position"].data.foreach_get("vector", flat)
    return flat.reshape(-1, 3).astype(np.float64)


def volume_probe(volume) -> bpy.types.Object:
    """A mesh object whose geometry nodes turn `volume` into its surface at density > 0, in world space."""
    tree = bpy.data.node_groups.new(f"probe {volume.name}", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    info = tree.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = volume
    info.transform_space = "RELATIVE"
    to_mesh = tree.nodes.new("GeometryNodeVolumeToMesh")
    to_mesh.inputs["Threshold"].default_value = 1e-6
    out = tree.nodes.new("NodeGroupOutput")
    tree.links.new(info.outputs["Geometry"], to_mesh.inputs["Volume"])
    tree.links.new(to_mesh.outputs["Mesh"], out.inputs[0])
    probe = bpy.data.objects.new(f"probe {volume.name}", bpy.data.meshes.new(f"probe {volume.name}"))
    bpy.context.scene.collection.objects.link(probe)
    probe.modifiers.new("probe", "NODES").node_group = tree
    return probe


def mesh_bounds(ob, depsgraph) -> list | None:
    ev = ob.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    coords = np.zeros(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", coords)
    ev.to_mesh_clear()
    return world_bounds(ev, coords.reshape(-1, 3))


def describe(ob, depsgraph, probes: dict) -> dict:
    ev = ob.evaluated_get(depsgraph)
    rec = {"type": ob.type, "parent": ob.parent.name if ob.parent else None}
    if ob.type == "POINTCLOUD":
        data = ev.data
        rec["count"] = len(data.points)
        rec["attributes"] = sorted(a.name for a in data.attributes)
        rec["materials"] = [m.name for m in data.materials if m is not None]
        coords = positions(data, len(data.points))
        rec["bounds"] = world_bounds(ev, coords)
        camera = bpy.context.scene.camera
        if camera is not None and len(coords):
            m = np.array(ev.matrix_world)
            world = coords[:PROJECTED] @ m[:3, :3].T + m[:3, 3]
            view = [world_to_camera_view(bpy.context.scene, camera, Vector(p)) for p in world]
            rec["image_xy"] = [[v.x, v.y] for v in view]
        if "id" in data.attributes and len(data.points):
            ids = np.zeros(len(data.points), dtype=np.int32)
            data.attributes["id"].data.foreach_get("value", ids)
            rec["id_range"] = [int(ids.min()), int(ids.max())]
            rec["id_type"] = data.attributes["id"].data_type
    elif ob.type == "MESH":
        mesh = ev.to_mesh()
        rec["count"] = len(mesh.vertices)
        rec["faces"] = len(mesh.polygons)
        rec["attributes"] = sorted(a.name for a in mesh.attributes)
        coords = np.zeros(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", coords)
        rec["bounds"] = world_bounds(ev, coords.reshape(-1, 3))
        rec["materials"] = [m.name for m in mesh.materials if m is not None]
        ev.to_mesh_clear()
    elif ob.type == "VOLUME":
        data = ev.data
        data.grids.load()
        rec["grids"] = sorted(g.name for g in data.grids)
        rec["is_sequence"] = bool(data.is_sequence)
        rec["frame_file"] = data.grids.frame_filepath  # the file Blender shows at this scene frame
        rec["bounds"] = mesh_bounds(probes[ob.name], depsgraph)
    elif ob.type == "CAMERA":
        cam = ob.data
        rec.update(
            lens=cam.lens,
            sensor_width=cam.sensor_width,
            sensor_height=cam.sensor_height,
            sensor_fit=cam.sensor_fit,
            angle_y=cam.angle_y,
            angle_x=cam.angle_x,
            clip=[cam.clip_start, cam.clip_end],
            location=list(ob.matrix_world.translation),
        )
    elif ob.type == "LIGHT":
        rec.update(light=ob.data.type, location=list(ob.matrix_world.translation))
    return rec


def main(stage: str, frames: list[int], resolution: tuple[int, int] | None) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.wm.usd_import(filepath=stage, import_volumes=True, import_cameras=True, import_lights=True)
    scene = bpy.context.scene
    cameras = [ob for ob in scene.objects if ob.type == "CAMERA"]
    if cameras:
        scene.camera = cameras[0]
    if resolution:
        scene.render.resolution_x, scene.render.resolution_y = resolution
        scene.render.resolution_percentage = 100
    imported = list(scene.objects)
    probes = {ob.name: volume_probe(ob) for ob in imported if ob.type == "VOLUME"}
    out = {
        "import": sorted(result),
        "blender": bpy.app.version_string,
        "frame_range": [scene.frame_start, scene.frame_end],
        "fps": scene.render.fps / scene.render.fps_base,
        "frames": {},
    }
    for f in frames:
        scene.frame_set(f)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        out["frames"][str(f)] = {ob.name: describe(ob, depsgraph, probes) for ob in imported}
    return out


if __name__ == "__main__":
    size = tuple(int(x) for x in sys.argv[3].split("x")) if len(sys.argv) > 3 else None
    print("TALLOW-JSON " + json.dumps(main(sys.argv[1], [int(x) for x in sys.argv[2].split(",")], size)))
