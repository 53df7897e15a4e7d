#include "commands.h"
#include "flags.h"
#include "pattern/colour_stripes.h"
#include "pattern/gray_code.h"
#include "calib/board_detect.h"
#include "sim/board_session.h"
#include "sim/sim_rig.h"
#include "sim/turntable.h"
#include "util/parse.h"
#include "util/error.h"
#include "util/logging.h"

namespace stria {
namespace {

// "x,y,z" -> a vector; InputError naming the flag otherwise.
Eigen::Vector3d ParseVectorFlag(const std::string& flag, const std::string& text) {
  Eigen::Vector3d vector;
  size_t start = 0;
  for (int i = 0; i < 3; ++i) {
    const size_t comma = i < 2 ? text.find(',', start) : text.size();
    const std::optional<double> value =
        comma == std::string::npos ? std::nullopt : ParseDouble(text.substr(start, comma - start));
    if (!value) {
      ThrowInputError("stria simulate --" + flag, "'" + text + "' is not three numbers x,y,z",
                      "Give it as --" + flag + " 0,-1,0");
    }
    vector[i] = *value;
    start = comma + 1;
  }
  return vector;
}

}  // namespace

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
                   "stria simulate: render a Gray-code (or colour-stripe) scan of a known scene with the simulated rig.\n\n"
                   "Example:\n"
                   "  stria simulate --scene sphere --out scans/sphere\n"
                   "  stria reconstruct scans/sphere --out scans/sphere/reconstruction\n"
                   "  stria simulate --scene bunny --views 12 --out scans/bunny12   (a turntable session)\n"
                   "  stria simulate --scene board --poses 20 --out scans/cal       (a calibration session)\n"
                   "  stria simulate --scene bar --pattern colour-stripes --out scans/bar  (one-shot colour stripes)\n\n"
                   "The session holds the frames, the rig's true calibration and the ground truth (depth, projector\n"
                   "coordinates, normals, lit/shadow labels, the scene mesh), so reconstructions of it are measured.");
  flags.AddString("out", &out, "session folder to write");
  flags.AddString("scene", &options.scene.name, "plane, sphere, box, step, vgroove, bunny, mesh, board, or bar");
  flags.AddString("mesh", &options.scene.mesh_path, "mesh file (PLY, OBJ, STL) for --scene mesh");
  flags.AddDouble("mesh-scale", &options.scene.mesh_scale, "mm per mesh unit; 0 fits the mesh to --size");
  flags.AddDouble("distance", &options.scene.distance_mm, "distance of the scene from the camera, mm");
  flags.AddDouble("size", &options.scene.size_mm, "object size in mm; 0 = the scene's default");
  flags.AddDouble("albedo", &options.scene.albedo, "object reflectance, (0, 1]");
  flags.AddBool("backdrop", &options.scene.backdrop, "put a wall behind objects");
  flags.AddString("pattern", &pattern, "pattern family: gray or colour-stripes");
  ColourStripeOptions stripes;
  stripes.projector_width = options.rig.projector.width;
  stripes.projector_height = options.rig.projector.height;
  flags.AddInt("stripe-width", &stripes.stripe_width_px, "colour-stripes: stripe width, projector pixels");
  flags.AddInt("stripe-spacing", &stripes.spacing_px, "colour-stripes: black gap between stripes, projector pixels");
  flags.AddInt("debruijn-k", &stripes.k, "colour-stripes: transitions per symbol (2..7)");
  flags.AddInt("debruijn-n", &stripes.n, "colour-stripes: de Bruijn order");
  flags.AddBool("colour-calibration-frames", &stripes.calibration_frames,
                "colour-stripes: add white, black, red, green, blue frames (camera colour response)");
  flags.AddString("texture", &options.scene.texture, "surface texture: none, checker or noise");
  flags.AddDouble("texture-period", &options.scene.texture_period_mm, "texture period, mm");
  flags.AddDouble("texture-contrast", &options.scene.texture_contrast, "texture contrast, [0, 1]");
  flags.AddBool("columns-only", &columns_only, "project column codes only (triangulated ray-plane)");
  flags.AddDouble("noise", &options.photometry.noise_sigma, "sensor noise sigma, fraction of full scale");
  flags.AddDouble("ambient", &options.photometry.ambient, "ambient light, fraction of full scale");
  flags.AddDouble("projector-blur", &options.photometry.projector_defocus_px, "projector defocus sigma, px");
  flags.AddDouble("camera-blur", &options.photometry.camera_defocus_px, "camera defocus sigma, px");
  flags.AddDouble("gamma", &options.photometry.camera_gamma, "camera gamma");
  flags.AddInt("bit-depth", &options.photometry.bit_depth, "8 or 16");
  flags.AddInt("supersampling", &options.photometry.supersampling, "rays per pixel per axis");
  TurntableSimOptions turntable;
  turntable.views = 1;
  std::string axis_text = "0,-1,0";
  std::string axis_point_text;
  flags.AddInt("views", &turntable.views,
               "turntable views (> 1: the object on a turntable, one view every 360/N degrees, in one session)");
  flags.AddDouble("first-deg", &turntable.first_deg, "turntable angle of view 0, degrees");
  flags.AddString("turntable-axis", &axis_text, "turntable axis direction x,y,z in the camera frame (up: 0,-1,0)");
  flags.AddString("turntable-point", &axis_point_text,
                  "a point x,y,z (mm, camera frame) on the turntable axis; default 0,0,<distance>");
  flags.AddString("empty-scene", &turntable.empty_scene,
                  "turntable: also capture the scene without the object: none, white (one frame) or all");
  double board_step_deg = 15;
  flags.AddDouble("step-deg", &board_step_deg,
                  "--scene board --views N: the board on the turntable, N views this far apart, centred on "
                  "--first-deg (for stria calibrate-turntable)");
  BoardPoseOptions board_poses;
  std::string board_size = "9x7";
  flags.AddInt("poses", &board_poses.poses, "--scene board: number of random board poses (views)");
  flags.AddString("board", &board_size,
                  "--scene board: chessboard inner corners COLSxROWS, or a ChArUco board "
                  "charuco:SXxSY:SQUARE_MM:MARKER_MM:DICT (squares), e.g. charuco:10x8:20:15:DICT_4X4_50");
  flags.AddDouble("square", &options.scene.board_square_mm, "--scene board: square side, mm");
  flags.AddInt("partial-poses", &board_poses.partial_poses,
               "--scene board: of the --poses, this many (the last) leave part of the board out of the camera's "
               "view (for ChArUco boards)");
  double rig_scale = 1;
  flags.AddDouble("rig-scale", &rig_scale,
                  "scale the simulated rig's image sizes and focal lengths (0.5: a 640x512 camera), for quick runs");
  int seed = static_cast<int>(options.seed);
  flags.AddInt("seed", &seed, "noise seed");
  flags.AddBool("overwrite", &overwrite, "replace an existing session in --out");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  if (pattern != "gray" && pattern != kColourStripesFamily) {
    ThrowInputError("stria simulate --pattern", "'" + pattern + "' is not a pattern family Stria has",
                    "Use --pattern gray or --pattern colour-stripes");
  }
  options.seed = static_cast<uint64_t>(seed);
  if (rig_scale != 1) {
    if (!(rig_scale > 0.05 && rig_scale <= 4)) {
      ThrowInputError("stria simulate --rig-scale", std::to_string(rig_scale) + " is out of range",
                      "Give a scale in (0.05, 4], e.g. 0.5");
    }
    options.rig = ScaledSimCalibration(rig_scale);
    code.projector_width = options.rig.projector.width;
    code.projector_height = options.rig.projector.height;
    stripes.projector_width = options.rig.projector.width;
    stripes.projector_height = options.rig.projector.height;
  }
  if (columns_only) code.rows = false;
  LogHeading("simulate " + options.scene.name);
  if (options.scene.name == "board") {
    const ChessboardSpec board = ParseBoard(board_size, options.scene.board_square_mm, "stria simulate --board");
    options.scene.board_cols = board.cols;
    options.scene.board_rows = board.rows;
    options.scene.board_square_mm = board.square_mm;
    if (board.kind == BoardKind::kCharuco) {
      options.scene.board_marker_mm = board.marker_mm;
      options.scene.board_dictionary = board.dictionary;
    }
    if (turntable.views > 1) {
      options.scene.turntable_axis = ParseVectorFlag("turntable-axis", axis_text);
      options.scene.turntable_point_mm = axis_point_text.empty()
                                             ? Eigen::Vector3d(0, 0, options.scene.distance_mm)
                                             : ParseVectorFlag("turntable-point", axis_point_text);
      TurntableBoardSimOptions on_table;
      on_table.views = turntable.views;
      on_table.step_deg = board_step_deg;
      on_table.first_deg = turntable.first_deg - board_step_deg * (turntable.views - 1) / 2;
      SimulateTurntableBoardSession(options, on_table, ToSpec(code), out, overwrite);
      STRIA_LOG(Info) << "session written to " << out << "; next: stria calibrate-turntable --session " << out
                      << " --calibration " << out << "/ground_truth/calibration.yaml --board " << board_size
                      << " --square " << options.scene.board_square_mm << " --out " << out << "/axis.yaml";
      return 0;
    }
    board_poses.seed = options.seed;
    const BoardTruth truth = RandomBoardPoses(options.rig, options.scene, board_poses);
    SimulateBoardSession(options, ToSpec(code), truth, out, overwrite);
    STRIA_LOG(Info) << "session written to " << out << "; next: stria calibrate --session " << out << " --board "
                    << board_size << " --square " << options.scene.board_square_mm << " --out " << out
                    << "/calibration.yaml --non-interactive";
    return 0;
  }
  if (turntable.views > 1) {
    options.scene.turntable_axis = ParseVectorFlag("turntable-axis", axis_text);
    options.scene.turntable_point_mm = axis_point_text.empty() ? Eigen::Vector3d(0, 0, options.scene.distance_mm)
                                                               : ParseVectorFlag("turntable-point", axis_point_text);
    SimulateTurntableSession(options, turntable, pattern == kColourStripesFamily ? ToSpec(stripes) : ToSpec(code),
                             out, overwrite);
    STRIA_LOG(Info) << "session written to " << out << "; next: stria reconstruct " << out << " --out " << out
                    << "/reconstruction (every view), then stria carve " << out << "/reconstruction --out " << out
                    << "/carve";
    return 0;
  }
  if (turntable.views < 1) {
    ThrowInputError("stria simulate --views", std::to_string(turntable.views) + " views", "Give --views 1 or more");
  }
  SimulateSession(options, pattern == kColourStripesFamily ? ToSpec(stripes) : ToSpec(code), out, overwrite);
  STRIA_LOG(Info) << "session written to " << out << "; next: stria reconstruct " << out << " --out " << out
                  << "/reconstruction";
  return 0;
}

}  // namespace stria
