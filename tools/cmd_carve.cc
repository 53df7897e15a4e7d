#include <cstdio>
#include <string>

#include "commands.h"
#include "flags.h"
#include "pipeline/carve_scan.h"

namespace stria {

int RunCarve(int argc, char** argv) {
  CarveScanOptions options;
  std::string path;
  std::string out;
  FlagParser flags("carve",
                   "stria carve: carve the space a multi-view turntable scan proves empty; what is left contains the "
                   "object.\n\n"
                   "Example:\n"
                   "  stria simulate --scene bunny --size 100 --views 12 --out bunny12\n"
                   "  stria reconstruct bunny12 --out bunny12/reconstruction\n"
                   "  stria carve bunny12/reconstruction --out bunny12/carve --voxel 1\n\n"
                   "SESSION-OR-RECONSTRUCTION is the session folder, or a reconstruction folder inside it (views\n"
                   "missing from the reconstruction are reconstructed first). Writes carve.ply (the carve's\n"
                   "boundary, turntable frame, mm) and report.json (containment of the true surface and IoU with\n"
                   "the true solid where the session has ground truth, sizes, timings). docs/carving.md explains.");
  flags.AddPositional("SESSION-OR-RECONSTRUCTION", &path, "session folder, or its reconstruction folder");
  flags.AddString("out", &out, "output folder");
  flags.AddDouble("voxel", &options.carve.voxel_mm, "finest voxel edge, mm");
  flags.AddDouble("margin", &options.carve.margin_mm, "free space ends this far before each decoded point, mm");
  flags.AddInt("dilate", &options.carve.dilate_px, "erode the free-space evidence by this many pixels");
  flags.AddBool("projector-rays", &options.carve.use_projector, "carve the projector ray to each point too");
  flags.AddDouble("box-radius", &options.box_radius_mm, "working box: half its width about the axis, mm");
  flags.AddDouble("box-height", &options.box_height_mm, "working box: its height above the plate, mm");
  flags.AddInt("max-depth", &options.carve.max_depth, "octree levels at most");
  flags.AddString("reconstruction", &options.reconstruction,
                  "folder of the views' reconstructions (default: SESSION/reconstruction)");
  flags.AddBool("evaluate", &options.evaluate, "measure against the session's ground truth");
  flags.AddBool("empty-scene", &options.use_empty_scene,
                "carve the rays of pixels that match the session's empty-scene capture (docs/carving.md)");
  flags.AddDouble("empty-noise", &options.empty_scene.noise_sigma,
                  "camera noise per frame for the empty-scene match, fraction of full scale");
  flags.AddBool("shadow-carving", &options.carve.shadow_carving,
                "also carve with the views' projector-shadow pixels (docs/carving.md, *Shadow carving*)");
  flags.AddInt("shadow-passes", &options.carve.shadow_passes, "shadow carving: rebuild passes");
  flags.AddDouble("shadow-contrast", &options.shadow.max_contrast,
                  "shadow carving: a pixel is dark below this white - black, fraction of full scale");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  options.reconstruct.write_previews = false;
  const CarveScanSummary summary = CarveScan(path, out, options);
  std::printf("%s\n", summary.BriefReport().c_str());
  return 0;
}

}  // namespace stria
