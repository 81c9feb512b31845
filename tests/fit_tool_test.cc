// pina_fit end to end on a small synthetic sequence of the default body (two
// frames, 160 x 144): without initial poses it fits the body first and uses
// those poses; frames an initial-poses file marks invalid are left out; bad
// input fails with one line and no output; colour images colour the avatar
// and its meshes, and without them the outputs are the uncoloured ones of
// before; SIGTERM in stage 2 leaves a
// checkpoint and the outputs and exits with 143, and --resume continues it;
// a missing, damaged or foreign checkpoint fails with one line. Short time
// limits: what is tested is the tool's plumbing (the fit itself is tested in
// fit/joint_fit_test, checkpoints in fit/joint_fit_checkpoint_test).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/joint_fit_checkpoint.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/loss_plot.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

#ifndef PINA_FIT_BINARY
#error "PINA_FIT_BINARY must name the pina_fit executable"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

// Small samples and budgets: seconds, not minutes.
const char kFastFlags[] =
    " --pretrain_time=3 --time_limit=6 --surface_points=300"
    " --normal_points=60 --off_surface_points=100 --network_iterations=10"
    " --init_max_points=400 --mise_base_resolution=16"
    " --mise_upsampling_steps=1";

ToolRun RunFit(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_FIT_BINARY, cwd, arguments + kFastFlags);
}

// root/seq: two frames of a walk, pina_synth's camera, with its perturbed
// initial poses (seq/init_poses.npz).
std::string MakeSequence(const std::string& root, bool color = false) {
  static const BodyModel body = MakeDefaultBody();
  SyntheticSequenceOptions options;
  const PoseSequence walk = MakeProceduralMotion("walk", 20, 90);
  for (int f = 0; f < 2; ++f) {
    options.poses.poses.push_back(walk.poses[2 * f]);
    options.poses.translations.push_back(walk.translations[2 * f]);
  }
  options.camera = CameraIntrinsics{160, 144, 126.0, 126.0, 79.5, 71.5};
  options.subject = ClothedSubjectPreset("naked");
  options.noise = SensorNoisePreset("clean");
  options.write_gt_meshes = false;
  options.write_color = color;
  const std::string seq = JoinPath(root, "seq");
  WriteSyntheticSequence(body, options, seq);
  return seq;
}

// pina_fit started in `cwd` with `arguments` (split at spaces, no quoting)
// and kFastFlags, then `extra`; stdout and stderr go to files in `cwd`. No
// shell in between: the pid is pina_fit's own, for kill().
pid_t StartFit(const std::string& cwd,
               const std::string& arguments,
               const std::string& extra) {
  // Everything the child needs is made before fork(): the child of a
  // multithreaded process may only make async-signal-safe calls.
  std::vector<std::string> words = {PINA_FIT_BINARY};
  std::istringstream split(arguments + kFastFlags + " " + extra);
  for (std::string word; split >> word;) words.push_back(word);
  std::vector<char*> argv;
  for (std::string& word : words) argv.push_back(word.data());
  argv.push_back(nullptr);
  // OMP_WAIT_POLICY set: the tool does not re-execute itself.
  std::vector<std::string> variables = {"OMP_WAIT_POLICY=PASSIVE"};
  for (char** variable = environ; *variable != nullptr; ++variable) {
    if (std::string(*variable).rfind("OMP_WAIT_POLICY=", 0) != 0) {
      variables.push_back(*variable);
    }
  }
  std::vector<char*> envp;
  for (std::string& variable : variables) envp.push_back(variable.data());
  envp.push_back(nullptr);
  const std::string out_path = JoinPath(cwd, "stdout.txt");
  const std::string err_path = JoinPath(cwd, "stderr.txt");
  const pid_t pid = fork();
  if (pid == 0) {
    const int out = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out < 0 || err < 0 || chdir(cwd.c_str()) != 0 ||
        dup2(out, STDOUT_FILENO) < 0 || dup2(err, STDERR_FILENO) < 0) {
      _exit(127);
    }
    execve(argv[0], argv.data(), envp.data());
    _exit(127);
  }
  return pid;
}

// Waits up to `seconds` for `pid` to exit: its exit status, or -1 when it
// did not exit normally or in time (then it is killed).
int WaitForExit(pid_t pid, double seconds) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return -1;
}

// Waits up to `seconds` for `text` to appear in the file at `path` while
// `pid` runs; false when it exits or the time is up first.
bool WaitForText(pid_t pid,
                 const std::string& path,
                 const std::string& text,
                 double seconds) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (fs::exists(path) &&
        ReadFileToString(path).find(text) != std::string::npos) {
      return true;
    }
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

TEST(FitTool, WithoutInitialPosesFitsTheBodyAndWritesTheAvatar) {
  const std::string root = MakeTestDir();
  MakeSequence(root);
  const ToolRun result =
      RunFit(root, "--flagfile=seq/seq.flags --init_poses= --output_dir=out");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  // The body fit ran and its poses started stage 2.
  EXPECT_TRUE(fs::exists(JoinPath(out, "init_poses.npz")));
  const std::string log = ReadFileToString(JoinPath(out, "pina_fit.log"));
  EXPECT_NE(log.find("fitting the body to every frame"), std::string::npos);
  EXPECT_NE(log.find("stage 2 done"), std::string::npos);

  const PoseSequence fitted = ReadPoseSequence(JoinPath(out, "poses.npz"));
  EXPECT_EQ(fitted.num_frames(), 2);
  const NpzArchive arrays = ReadNpz(JoinPath(out, "poses.npz"));
  EXPECT_EQ(arrays.at("valid").values, std::vector<double>({1, 1}));
  const Avatar avatar = ReadAvatar(JoinPath(out, "fitted.avatar"));
  EXPECT_FALSE(avatar.shape_parameters.empty());
  for (const char* mesh :
       {"canonical.ply", "meshes/000000.ply", "meshes/000001.ply"}) {
    EXPECT_GT(ReadMesh(JoinPath(out, mesh)).faces.size(), 500u) << mesh;
  }
  const std::string losses = ReadFileToString(JoinPath(out, "losses.csv"));
  EXPECT_NE(losses.find("\nposes,0,"), std::string::npos);
  EXPECT_NE(losses.find("\nnetworks,0,"), std::string::npos);
  // Its curves beside it.
  const Image<uint8_t> plot = ReadColorImage(JoinPath(out, "losses.png"));
  EXPECT_EQ(plot.width, LossPlotOptions().width);
  EXPECT_EQ(plot.height, LossPlotOptions().height);
  EXPECT_GT(std::count(plot.pixels.begin(), plot.pixels.end(), uint8_t{255}),
            0);
  const std::string errors =
      ReadFileToString(JoinPath(out, "frame_errors.csv"));
  EXPECT_EQ(std::count(errors.begin(), errors.end(), '\n'), 3) << errors;

  // Without colour images the outputs are those of before colour: the same
  // files (and the checkpoint), meshes without vertex colours, a version-1
  // avatar file.
  EXPECT_TRUE(fs::exists(JoinPath(out, "checkpoint/checkpoint.txt")));
  std::vector<std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(out)) {
    const std::string file = fs::relative(entry.path(), out).string();
    // The checkpoint's files are named by their generation.
    if (entry.is_regular_file() && file.rfind("checkpoint/", 0) != 0) {
      files.push_back(file);
    }
  }
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files,
            std::vector<std::string>({"body.npz",
                                      "canonical.ply",
                                      "fitted.avatar",
                                      "frame_errors.csv",
                                      "init_poses.npz",
                                      "losses.csv",
                                      "losses.png",
                                      "meshes/000000.ply",
                                      "meshes/000001.ply",
                                      "pina_fit.log",
                                      "poses.npz",
                                      "preview.png"}));
  EXPECT_FALSE(avatar.has_color());
  EXPECT_NE(ReadFileToString(JoinPath(out, "fitted.avatar"))
                .find("\"format_version\": 1"),
            std::string::npos);
  for (const char* mesh : {"canonical.ply", "meshes/000001.ply"}) {
    EXPECT_TRUE(ReadMesh(JoinPath(out, mesh)).vertex_colors.empty()) << mesh;
  }
  EXPECT_EQ(log.find("colour"), std::string::npos);

  // The finished fit's last checkpoint trains on for one more round (a time
  // limit that does not end it first), from the run's own body fit
  // (out/init_poses.npz) without fitting again.
  const JointFitCheckpoint finished =
      ReadJointFitCheckpoint(JoinPath(out, "checkpoint"));
  const ToolRun resumed =
      RunTool(PINA_FIT_BINARY,
              root,
              "--flagfile=seq/seq.flags --init_poses= --resume=out" +
                  std::string(kFastFlags) + " --time_limit=600 --mesh_every=0" +
                  " --max_rounds=" + std::to_string(finished.state.rounds + 1));
  ASSERT_EQ(resumed.exit_status, 0) << resumed.err;
  const std::string resumed_log =
      ReadFileToString(JoinPath(out, "pina_fit.log"));
  EXPECT_NE(resumed_log.find("stage 2 resumed"), std::string::npos);
  // Appended: the first run's lines are still there, its body fit ran once.
  EXPECT_LT(resumed_log.find("fitting the body to every frame"),
            resumed_log.find("stage 2 resumed"));
  EXPECT_EQ(resumed_log.rfind("fitting the body to every frame"),
            resumed_log.find("fitting the body to every frame"));
  const JointFitCheckpoint continued =
      ReadJointFitCheckpoint(JoinPath(out, "checkpoint"));
  EXPECT_EQ(continued.state.rounds, finished.state.rounds + 1);
  EXPECT_GT(continued.state.iterations.size(),
            finished.state.iterations.size());
}

TEST(FitTool, SigtermInStage2LeavesACheckpointThatResumes) {
  const std::string root = MakeTestDir();
  MakeSequence(root);
  const std::string out = JoinPath(root, "out");
  const std::string log = JoinPath(out, "pina_fit.log");
  // A long stage 2, so that the signal surely comes during it.
  const pid_t pid = StartFit(
      root, "--flagfile=seq/seq.flags --output_dir=out", "--time_limit=600");
  ASSERT_GT(pid, 0);
  // Generous: the machine may be busy; the line comes after stage 1 (3 s).
  ASSERT_TRUE(WaitForText(pid, log, "stage 2: round 0, poses iteration", 300))
      << (fs::exists(log) ? ReadFileToString(log) : "no log");
  kill(pid, SIGTERM);
  ASSERT_EQ(WaitForExit(pid, 300), 143)
      << ReadFileToString(JoinPath(root, "stderr.txt"));
  const std::string interrupted_log = ReadFileToString(log);
  EXPECT_NE(interrupted_log.find("stage 2 interrupted by SIGTERM"),
            std::string::npos);
  EXPECT_NE(interrupted_log.find("--resume=out"), std::string::npos);
  // The checkpoint of the state it stopped in, and the outputs of it.
  const JointFitCheckpoint checkpoint =
      ReadJointFitCheckpoint(JoinPath(out, "checkpoint"));
  EXPECT_GT(checkpoint.state.iterations.size(), 0u);
  EXPECT_LT(checkpoint.state.seconds, 600.0);
  EXPECT_EQ(checkpoint.info.at("fitted_frames"), "0,1");
  for (const char* file : {"fitted.avatar", "poses.npz", "losses.csv"}) {
    EXPECT_TRUE(fs::exists(JoinPath(out, file))) << file;
  }

  // The same command with --resume runs the rest of --time_limit (6 s in
  // all) and finishes.
  const ToolRun resumed =
      RunFit(root, "--flagfile=seq/seq.flags --output_dir=out --resume=out");
  ASSERT_EQ(resumed.exit_status, 0) << resumed.err;
  const std::string resumed_log = ReadFileToString(log);
  EXPECT_NE(resumed_log.find("stage 2 resumed from"), std::string::npos);
  EXPECT_NE(resumed_log.find("stage 2 done"), std::string::npos);
  EXPECT_EQ(resumed_log.find("stage 1", interrupted_log.size()),
            std::string::npos);
  const Avatar avatar = ReadAvatar(JoinPath(out, "fitted.avatar"));
  EXPECT_FALSE(avatar.shape_parameters.empty());
  EXPECT_EQ(ReadPoseSequence(JoinPath(out, "poses.npz")).num_frames(), 2);
  // losses.csv holds the iterations of both runs.
  const std::string losses = ReadFileToString(JoinPath(out, "losses.csv"));
  EXPECT_EQ(static_cast<size_t>(std::count(losses.begin(), losses.end(), '\n')),
            1 + ReadJointFitCheckpoint(JoinPath(out, "checkpoint"))
                    .state.iterations.size());
  EXPECT_NE(losses.find("\nposes,0,0,"), std::string::npos);
}

TEST(FitTool, AMissingDamagedOrForeignCheckpointFailsWithOneLine) {
  const std::string root = MakeTestDir();
  MakeSequence(root);
  ExpectOneLineError(RunFit(root, "--flagfile=seq/seq.flags --resume=none"),
                     "none/checkpoint/checkpoint.txt");
  // With a checkpoint after every round and the last one.
  ASSERT_EQ(RunFit(root,
                   "--flagfile=seq/seq.flags --output_dir=out --mesh_every=0 "
                   "--checkpoint_every=1e-9")
                .exit_status,
            0);
  const std::string log = ReadFileToString(JoinPath(root, "out/pina_fit.log"));
  size_t num_written = 0;
  for (size_t at = log.find("checkpoint after "); at != std::string::npos;
       at = log.find("checkpoint after ", at + 1)) {
    ++num_written;
  }
  const int rounds =
      ReadJointFitCheckpoint(JoinPath(root, "out/checkpoint")).state.rounds;
  EXPECT_GE(rounds, 1);
  EXPECT_EQ(num_written, static_cast<size_t>(rounds) + 1) << log;
  const auto resume = [&](const std::string& extra) {
    return RunTool(PINA_FIT_BINARY,
                   root,
                   "--flagfile=seq/seq.flags --resume=out" +
                       std::string(kFastFlags) + " " + extra);
  };
  ExpectOneLineError(resume("--output_dir=elsewhere"),
                     "a fit resumes in its own output folder");
  ExpectOneLineError(resume("--surface_points=299"),
                     "made with surface_points = 300, but this fit has "
                     "surface_points = 299");
  ExpectOneLineError(resume("--seed=5"), "seed = 1");
  ExpectOneLineError(
      resume("--last_frame=0"),
      "made for a fit of frames 0,1, but this input selects frames 0");
  const std::string manifest = JoinPath(root, "out/checkpoint/checkpoint.txt");
  const std::string text = ReadFileToString(manifest);
  WriteStringAtomically(manifest, text.substr(0, text.size() / 2));
  ExpectOneLineError(resume(""), "checkpoint.txt: truncated");
}

// With colour images (--color_dir in seq.flags) the colour is fused after
// stage 2: the avatar holds it, the canonical and posed meshes and the
// preview are coloured, and the log says how long it took.
TEST(FitTool, ColourImagesColourTheAvatarAndItsMeshes) {
  const std::string root = MakeTestDir();
  MakeSequence(root, /*color=*/true);
  const ToolRun result =
      RunFit(root, "--flagfile=seq/seq.flags --output_dir=out");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  const std::string log = ReadFileToString(JoinPath(out, "pina_fit.log"));
  EXPECT_NE(log.find("colour: fused from 2 frames in"), std::string::npos);
  const Avatar avatar = ReadAvatar(JoinPath(out, "fitted.avatar"));
  ASSERT_TRUE(avatar.has_color());
  const TriangleMesh canonical = ReadMesh(JoinPath(out, "canonical.ply"));
  ASSERT_EQ(canonical.vertex_colors.size(), canonical.vertices.size());
  EXPECT_EQ(avatar.color_mesh.num_vertices(), canonical.num_vertices());
  // The naked default body's albedo is mostly skin, shirt and trousers, none
  // of them the grey-green background: the mean is not the background.
  Eigen::Vector3f mean = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& color : canonical.vertex_colors) mean += color;
  mean /= static_cast<float>(canonical.num_vertices());
  EXPECT_GT((mean - SyntheticSequenceOptions().color_background).norm(), 0.05)
      << mean.transpose();
  const TriangleMesh posed = ReadMesh(JoinPath(out, "meshes/000001.ply"));
  EXPECT_EQ(posed.vertex_colors.size(), posed.vertices.size());
  // The preview is no longer clay only: some pixel is clearly blue (shirt or
  // trousers), which clay never is.
  const Image<uint8_t> preview = ReadColorImage(JoinPath(out, "preview.png"));
  int blue = 0;
  for (int i = 0; i < preview.width * preview.height; ++i) {
    blue += preview.pixels[3 * i + 2] > preview.pixels[3 * i] + 30;
  }
  EXPECT_GT(blue, 50);
}

TEST(FitTool, FramesMarkedInvalidAreLeftOut) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  // The sequence's initial poses with frame 1 marked invalid.
  NpzArchive arrays = ReadNpz(JoinPath(seq, "init_poses.npz"));
  NpyArray& valid = arrays["valid"];
  valid.shape = {2};
  valid.dtype = "|u1";
  valid.values = {1, 0};
  WriteNpz(JoinPath(root, "marked.npz"), arrays);
  const ToolRun result = RunFit(
      root,
      "--flagfile=seq/seq.flags --init_poses=marked.npz --output_dir=out "
      "--mesh_every=1");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  EXPECT_FALSE(fs::exists(JoinPath(out, "init_poses.npz")));  // No body fit.
  EXPECT_TRUE(fs::exists(JoinPath(out, "meshes/000000.ply")));
  EXPECT_FALSE(fs::exists(JoinPath(out, "meshes/000001.ply")));
  const NpzArchive written = ReadNpz(JoinPath(out, "poses.npz"));
  EXPECT_EQ(written.at("valid").values, std::vector<double>({1, 0}));
  // The left-out frame keeps its initial pose.
  const PoseSequence initial =
      ReadPoseSequence(JoinPath(seq, "init_poses.npz"));
  const PoseSequence fitted = ReadPoseSequence(JoinPath(out, "poses.npz"));
  EXPECT_EQ(fitted.poses[1], initial.poses[1]);
  EXPECT_EQ(fitted.translations[1], initial.translations[1]);
}

TEST(FitTool, BadInputFailsWithOneLineAndNoOutput) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  ExpectOneLineError(
      RunFit(root,
             "--flagfile=seq/seq.flags --output_dir=out --avatar=none.avatar"),
      "none.avatar");
  NpzArchive arrays = ReadNpz(JoinPath(seq, "init_poses.npz"));
  NpyArray& valid = arrays["valid"];
  valid.shape = {3};
  valid.values = {1, 1, 1};
  WriteNpz(JoinPath(root, "three.npz"), arrays);
  ExpectOneLineError(
      RunFit(
          root,
          "--flagfile=seq/seq.flags --init_poses=three.npz --output_dir=out"),
      "three.npz: 'valid' has 3 entries");
  ExpectOneLineError(RunFit(root, "--flagfile=seq/seq.flags"), "--output_dir");
  // A colour image that does not decode names the file.
  CreateDirectories(JoinPath(root, "color"));
  for (const char* name : {"000000.png", "000001.jpg"}) {
    WriteStringAtomically(JoinPath(root, "color/" + std::string(name)),
                          "not an image");
  }
  ExpectOneLineError(
      RunFit(root,
             "--flagfile=seq/seq.flags --output_dir=out --color_dir=color"),
      "000000.png: not a PNG file");
  fs::remove(JoinPath(root, "color/000000.png"));
  WritePng(JoinPath(root, "color/000000.png"), Image<uint8_t>(160, 144, 3));
  ExpectOneLineError(
      RunFit(root,
             "--flagfile=seq/seq.flags --output_dir=out --color_dir=color"),
      "000001.jpg: cannot decode the colour image");
  // The MISE flags are checked before the fit, as pina_animate checks them.
  ExpectOneLineError(RunTool(PINA_FIT_BINARY,
                             root,
                             "--flagfile=seq/seq.flags --output_dir=out"
                             " --mise_upsampling_steps=9"),
                     "--mise_upsampling_steps must be in 0..6, got 9");
  EXPECT_FALSE(fs::exists(JoinPath(root, "out")));
}

}  // namespace
}  // namespace pina
