#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.h"
#include "flags.h"
#include "calib/turntable_axis.h"
#include "capture/session.h"
#include "capture/station.h"
#include "pipeline/fuse_scan.h"
#include "pipeline/record.h"
#include "turntable_prompt.h"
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
  std::string rig;
  std::string axis_file;
  bool resume = false;
  TurntableRecordOptions turntable;
  FlagParser flags("scan",
                   "stria scan: a multi-view turntable session to a model: reconstruct each view, carve, fuse; at\n"
                   "the station it records the views first.\n\n"
                   "Example:\n"
                   "  stria simulate --scene bunny --size 100 --views 12 --out bunny12\n"
                   "  stria scan --session bunny12 --out bunny12/scan\n"
                   "  stria scan --rig station.yaml --views 12 --axis rig_turntable_axis.yaml --out scans/bunny\n"
                   "      (the station: you turn the table before each view; the axis from stria calibrate\n"
                   "       --turntable; the session goes to scans/bunny/session)\n\n"
                   "Writes OUT/reconstruction/view_<k>/ (as stria reconstruct) and OUT/model/ (as stria fuse).\n"
                   "docs/fusion.md explains.");
  flags.AddString("session", &session, "the multi-view session folder (with --rig: where to record it)");
  flags.AddString("out", &out, "output folder");
  flags.AddString("rig", &rig, "a station file: record the views there first (stria record --views)");
  flags.AddInt("views", &turntable.views, "--rig: views to record");
  flags.AddDouble("first-deg", &turntable.first_deg, "--rig: the angle of view 0, degrees");
  flags.AddDouble("step-deg", &turntable.step_deg, "--rig: degrees between views (default 360 / views)");
  flags.AddString("axis", &axis_file,
                  "a turntable axis file (stria calibrate --turntable, stria calibrate-turntable) written into the "
                  "session before fusing");
  flags.AddBool("resume", &resume, "--rig: go on with a recording that stopped");
  std::string registration = "turntable";
  AddFuseFlags(&flags, &options, &registration);
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  if (rig.empty() && session.empty()) {
    ThrowInputError("stria scan", "needs --session (a recorded session) or --rig (a station to record at)",
                    "See stria scan --help");
  }
  SetRegistration(registration, &options);
  if (!rig.empty()) {
    if (session.empty()) session = out + "/session";
    const StationConfig station = ReadStationConfig(rig);
    RecordOptions record;
    record.out = session;
    record.resume = resume;
    const std::vector<RecordSummary> summaries =
        RecordTurntableScan(station, record, turntable, OperatorTurnsTable(station));
    const bool any = std::filesystem::exists(session + "/" + kManifestName);
    const int recorded = any ? static_cast<int>(Session::Open(session).Views().size()) : 0;
    std::printf("%zu views recorded into %s (it holds %d of %d)\n", summaries.size(), session.c_str(), recorded,
                turntable.views);
    if (recorded < turntable.views) {
      std::printf("stopped before every view was recorded; go on with the same command and --resume\n");
      return 0;
    }
  }
  if (!axis_file.empty()) ApplyTurntableAxis(session, ReadTurntableAxisFile(axis_file));
  if (!Session::Open(session).manifest().turntable.known) {
    ThrowInputError(session, "has no turntable axis",
                    "Calibrate it from a board on the turntable (stria calibrate --turntable, or stria "
                    "calibrate-turntable) and pass the axis file with --axis");
  }
  options.reconstruct.write_previews = false;
  if (options.reconstruction.empty()) options.reconstruction = out + "/reconstruction";
  const FuseScanSummary summary = FuseScan(session, out + "/model", options);
  std::printf("%s\n", summary.BriefReport().c_str());
  return 0;
}

}  // namespace stria
