#include "commands.h"
#include "flags.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/logging.h"

namespace stria {

int RunSimulate(int argc, char** argv) {
  SimRigOptions options;
  GrayCodeOptions code;
  code.projector_width = options.rig.projector.width;
  code.projector_height = options.rig.projector.height;
  std::string out;
  std::string pattern = "gray";
  bool columns_only = false;
  bool overwrite = false;
  FlagParser flags("simulate",
                   "stria simulate: render a Gray-code scan of a known scene with the simulated rig.\n\n"
                   "Example:\n"
                   "  stria simulate --scene sphere --out scans/sphere\n"
                   "  stria reconstruct scans/sphere --out scans/sphere/reconstruction\n\n"
                   "The session holds the frames, the rig's true calibration and the ground truth (depth, projector\n"
                   "coordinates, normals, lit/shadow labels, the scene mesh), so reconstructions of it are measured.");
  flags.AddString("out", &out, "session folder to write");
  flags.AddString("scene", &options.scene.name, "plane, sphere, box, step, vgroove, bunny, or mesh");
  flags.AddString("mesh", &options.scene.mesh_path, "mesh file (PLY, OBJ, STL) for --scene mesh");
  flags.AddDouble("mesh-scale", &options.scene.mesh_scale, "mm per mesh unit; 0 fits the mesh to --size");
  flags.AddDouble("distance", &options.scene.distance_mm, "distance of the scene from the camera, mm");
  flags.AddDouble("size", &options.scene.size_mm, "object size in mm; 0 = the scene's default");
  flags.AddDouble("albedo", &options.scene.albedo, "object reflectance, (0, 1]");
  flags.AddBool("backdrop", &options.scene.backdrop, "put a wall behind objects");
  flags.AddString("pattern", &pattern, "pattern family: gray");
  flags.AddBool("columns-only", &columns_only, "project column codes only (triangulated ray-plane)");
  flags.AddDouble("noise", &options.photometry.noise_sigma, "sensor noise sigma, fraction of full scale");
  flags.AddDouble("ambient", &options.photometry.ambient, "ambient light, fraction of full scale");
  flags.AddDouble("projector-blur", &options.photometry.projector_defocus_px, "projector defocus sigma, px");
  flags.AddDouble("camera-blur", &options.photometry.camera_defocus_px, "camera defocus sigma, px");
  flags.AddDouble("gamma", &options.photometry.camera_gamma, "camera gamma");
  flags.AddInt("bit-depth", &options.photometry.bit_depth, "8 or 16");
  flags.AddInt("supersampling", &options.photometry.supersampling, "rays per pixel per axis");
  int seed = static_cast<int>(options.seed);
  flags.AddInt("seed", &seed, "noise seed");
  flags.AddBool("overwrite", &overwrite, "replace an existing session in --out");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  if (pattern != "gray") {
    ThrowInputError("stria simulate --pattern", "'" + pattern + "' is not a pattern family Stria has",
                    "Use --pattern gray");
  }
  options.seed = static_cast<uint64_t>(seed);
  if (columns_only) code.rows = false;
  LogHeading("simulate " + options.scene.name);
  SimulateSession(options, ToSpec(code), out, overwrite);
  STRIA_LOG(Info) << "session written to " << out << "; next: stria reconstruct " << out << " --out " << out
                  << "/reconstruction";
  return 0;
}

}  // namespace stria
