#include <cstdio>
#include <string>

#include "commands.h"
#include "flags.h"
#include "pipeline/fuse_scan.h"
#include "util/error.h"

namespace stria {
namespace {

void AddFuseFlags(FlagParser* flags, FuseScanOptions* options, std::string* registration) {
  flags->AddDouble("voxel", &options->fuse.tsdf.voxel_mm, "TSDF voxel edge, mm");
  flags->AddDouble("truncation", &options->fuse.tsdf.truncation_mm, "TSDF truncation, mm (0 = 4 voxels)");
  flags->AddBool("fill-holes", &options->fuse.tsdf.fill_holes, "close the surface where empty meets unseen");
  flags->AddBool("carve", &options->use_carve, "bound the hole filling by the carve (src/carve)");
  flags->AddInt("fill-closing", &options->fuse.tsdf.fill_closing_voxels,
                "close gaps of about 2 N voxels in the hole filling's solid (tunnels of seen-through pixels)");
  flags->AddInt("fill-diffusion", &options->fuse.tsdf.diffusion_iterations,
                "sweeps of the fill's volumetric diffusion beside the measured surface (0 = off)");
  flags->AddBool("fill-diffusion-topology", &options->fuse.tsdf.diffusion_keeps_topology,
                 "the diffusion keeps the fill's genus (moves only simple voxels outside)");
  flags->AddBool("genus-zero", &options->fuse.tsdf.genus_zero,
                 "make the surface a sphere (one part, no handle; for objects of genus 0)");
  flags->AddInt("fill-diffusion-band", &options->fuse.tsdf.diffusion_band_voxels,
                "the diffusion's reach from the measured surface, voxels");
  flags->AddDouble("support-band", &options->support_band_mm,
                   "band above the plate where the object's cross-section is extruded down, mm (0 = off)");
  flags->AddDouble("carve-voxel", &options->carve.voxel_mm, "the carve's voxel edge, mm");
  flags->AddBool("skip-registration", &options->fuse.skip_registration, "trust the turntable poses as they are");
  flags->AddString("registration", registration,
                   "turntable (one axis and an angle per view, refined together) or icp (every view free)");
  flags->AddDouble("icp-distance", &options->fuse.registration.max_correspondence_mm,
                   "ICP: correspondences farther apart are rejected (first round), mm");
  flags->AddDouble("icp-final-distance", &options->fuse.registration.final_correspondence_mm,
                   "ICP: the same in the last round, mm");
  flags->AddInt("icp-iterations", &options->fuse.registration.max_iterations, "ICP iterations per view and round");
  flags->AddDouble("box-radius", &options->box_radius_mm, "working box: half its width about the axis, mm");
  flags->AddDouble("box-height", &options->box_height_mm, "working box: its height above the plate, mm");
  flags->AddString("reconstruction", &options->reconstruction,
                   "folder of the views' reconstructions (default: SESSION/reconstruction)");
  flags->AddDouble("perturb-deg", &options->perturb_deg,
                   "start from a turntable axis turned by this much and view angles off by +-this much, deg "
                   "(the registration's check on a simulated session; docs/fusion.md)");
  flags->AddDouble("perturb-mm", &options->perturb_mm, "start from a turntable axis moved this far across, mm");
  flags->AddBool("evaluate", &options->evaluate, "measure against the session's ground truth");
}

// --registration's value into the options.
void SetRegistration(const std::string& registration, FuseScanOptions* options) {
  if (registration == "turntable") {
    options->fuse.registration.model = RegistrationModel::kTurntable;
  } else if (registration == "icp") {
    options->fuse.registration.model = RegistrationModel::kIcp;
  } else {
    ThrowInputError("--registration " + registration, "is not a registration model", "Use turntable or icp");
  }
}

}  // namespace

int RunFuse(int argc, char** argv) {
  FuseScanOptions options;
  std::string path;
  std::string out;
  FlagParser flags("fuse",
                   "stria fuse: fuse the views of a multi-view turntable scan into one watertight mesh.\n\n"
                   "Example:\n"
                   "  stria simulate --scene bunny --size 100 --views 12 --out bunny12\n"
                   "  stria reconstruct bunny12 --out bunny12/reconstruction\n"
                   "  stria fuse bunny12/reconstruction --out bunny12/model\n\n"
                   "RECONSTRUCTION-OR-SESSION is a reconstruction folder inside a session, or the session folder\n"
                   "(views missing from the reconstruction are reconstructed first). Each view is filtered (depth\n"
                   "edges, outliers, grazing points), registered from the turntable poses (the axis and each view's\n"
                   "angle refined on the clouds, point to plane; --registration icp frees every view), and fused\n"
                   "in a TSDF inside the carve (made from the registered poses); holes close where empty meets\n"
                   "unseen space, the fill beside the measured surface continuing it (volumetric diffusion), and\n"
                   "the surface is made genus 0 (--genus-zero=false keeps handles). Writes, in the\n"
                   "turntable frame: mesh.ply, mesh.stl, mesh.obj, cloud.ply, cloud.pcd, fuse.json and report.json\n"
                   "(accuracy, completeness and F-score where the session has ground truth). docs/fusion.md explains.");
  flags.AddPositional("RECONSTRUCTION-OR-SESSION", &path, "reconstruction folder, or the session folder");
  flags.AddString("out", &out, "output folder");
  std::string registration = "turntable";
  AddFuseFlags(&flags, &options, &registration);
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  SetRegistration(registration, &options);
  options.reconstruct.write_previews = false;
  const FuseScanSummary summary = FuseScan(path, out, options);
  std::printf("%s\n", summary.BriefReport().c_str());
  return 0;
}

int RunScan(int argc, char** argv) {
  FuseScanOptions options;
  std::string session;
  std::string out;
  FlagParser flags("scan",
                   "stria scan: a recorded or simulated multi-view session to a model: reconstruct each view, carve,\n"
                   "fuse.\n\n"
                   "Example:\n"
                   "  stria simulate --scene bunny --size 100 --views 12 --out bunny12\n"
                   "  stria scan --session bunny12 --out bunny12/scan\n\n"
                   "Writes OUT/reconstruction/view_<k>/ (as stria reconstruct) and OUT/model/ (as stria fuse).\n"
                   "docs/fusion.md explains.");
  flags.AddString("session", &session, "the multi-view session folder");
  flags.AddString("out", &out, "output folder");
  std::string registration = "turntable";
  AddFuseFlags(&flags, &options, &registration);
  flags.Require("session");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  SetRegistration(registration, &options);
  options.reconstruct.write_previews = false;
  if (options.reconstruction.empty()) options.reconstruction = out + "/reconstruction";
  const FuseScanSummary summary = FuseScan(session, out + "/model", options);
  std::printf("%s\n", summary.BriefReport().c_str());
  return 0;
}

}  // namespace stria
