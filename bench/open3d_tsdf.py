#!/usr/bin/python3
"""Open3D 0.16's ScalableTSDFVolume on the depth maps bench/fuse_bench.cc writes: the reference fuser of the
fusion benchmark (docs/fusion.md). Run by the benchmark as: /usr/bin/python3 open3d_tsdf.py FOLDER

FOLDER/scene.json gives the pinhole intrinsics, the voxel and truncation (mm) and, per view, a raw little-endian
float32 depth map (camera Z in mm, 0 where none) and its camera_from_turntable pose (4x4, row-major). Writes
FOLDER/open3d_mesh.ply (turntable frame, mm) and prints one JSON line with the times and the peak RSS.
"""
import json
import resource
import sys
import time

import numpy as np
import open3d as o3d


def main():
    folder = sys.argv[1]
    with open(folder + "/scene.json") as f:
        scene = json.load(f)
    width, height = scene["width"], scene["height"]
    intrinsic = o3d.camera.PinholeCameraIntrinsic(width, height, scene["fx"], scene["fy"], scene["cx"], scene["cy"])
    depths = []
    for view in scene["views"]:
        depth = np.fromfile(folder + "/" + view["depth"], dtype="<f4").reshape(height, width)
        depths.append((depth, np.array(view["camera_from_turntable"], dtype=np.float64).reshape(4, 4)))
    colour = o3d.geometry.Image(np.zeros((height, width, 3), dtype=np.uint8))
    start = time.perf_counter()
    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=scene["voxel_mm"], sdf_trunc=scene["truncation_mm"],
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor)
    for depth, extrinsic in depths:
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            colour, o3d.geometry.Image(depth), depth_scale=1.0, depth_trunc=scene["depth_trunc_mm"],
            convert_rgb_to_intensity=False)
        volume.integrate(rgbd, intrinsic, extrinsic)
    integrated = time.perf_counter()
    mesh = volume.extract_triangle_mesh()
    extracted = time.perf_counter()
    o3d.io.write_triangle_mesh(folder + "/open3d_mesh.ply", mesh, write_ascii=False, write_vertex_normals=False,
                               write_vertex_colors=False)
    print(json.dumps({
        "integrate_s": integrated - start,
        "extract_s": extracted - integrated,
        "vertices": len(mesh.vertices),
        "triangles": len(mesh.triangles),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "open3d": o3d.__version__,
    }))


if __name__ == "__main__":
    main()
