// pina_eval and pina_bench end to end: a mesh against itself and a scaled
// copy, folders matched by file name, the CSV, a tiny generated scenario
// folder, and bad inputs that must fail with one `error: <file>: ...` line,
// exit status 1 and no output file.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

#if !defined(PINA_EVAL_BINARY) || !defined(PINA_BENCH_BINARY)
#error "PINA_EVAL_BINARY and PINA_BENCH_BINARY must name the tools"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

ToolRun RunEval(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_EVAL_BINARY, cwd, arguments);
}

// The bad-input contract: exit 1, one line on stderr starting with `prefix`.
void ExpectOneErrorLineStartingWith(const ToolRun& result,
                                    const std::string& prefix) {
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.err.rfind(prefix, 0), 0u) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1)
      << result.err;
}

TriangleMesh Sphere(double radius) {
  return MakeIcosphere(Eigen::Vector3d(0, 1, 0), radius, 3);
}

TEST(EvalTool, MeshAgainstItselfIsPerfect) {
  const std::string dir = MakeTestDir();
  WriteMesh(JoinPath(dir, "sphere.ply"), Sphere(0.3));
  const ToolRun result =
      RunEval(dir,
              "--pred=sphere.ply --gt=sphere.ply --csv=out/metrics.csv "
              "--num_samples=20000");
  ASSERT_EQ(result.exit_status, 1) << "--csv into a missing folder";
  CreateDirectories(JoinPath(dir, "out"));
  const ToolRun ok =
      RunEval(dir,
              "--pred=sphere.ply --gt=sphere.ply --csv=out/metrics.csv "
              "--num_samples=20000");
  ASSERT_EQ(ok.exit_status, 0) << ok.err;
  EXPECT_EQ(ok.out, "IoU: 1.0000\nChamfer-L2 (cm): 0.0000\nNC: 1.0000\n");
  const std::string csv = ReadFileToString(JoinPath(dir, "out/metrics.csv"));
  EXPECT_EQ(csv.rfind("file,iou,volume_iou,chamfer_l2_cm,normal_consistency\n"
                      "sphere.ply,1,1,",
                      0),
            0u)
      << csv;
}

TEST(EvalTool, ScaledSphereAndFoldersMatchedByName) {
  const std::string dir = MakeTestDir();
  CreateDirectories(JoinPath(dir, "pred"));
  CreateDirectories(JoinPath(dir, "gt"));
  WriteMesh(JoinPath(dir, "gt/a.ply"), Sphere(0.3));
  WriteMesh(JoinPath(dir, "gt/b.obj"), Sphere(0.3));
  WriteMesh(JoinPath(dir, "pred/a.ply"), Sphere(0.3));
  WriteMesh(JoinPath(dir, "pred/b.ply"), Sphere(0.32));  // Other extension.
  std::ofstream(JoinPath(dir, "gt/notes.txt")) << "ignored";
  const ToolRun result =
      RunEval(dir, "--pred=pred --gt=gt --csv=table.csv --num_samples=20000");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  EXPECT_NE(result.out.find("| a.ply | 1.0000 | 0.0000 | 1.0000 | 1.0000 |"),
            std::string::npos)
      << result.out;
  // Concentric spheres 2 cm apart: Chamfer 2 cm; the mean row and lines.
  const size_t b_row = result.out.find("| b.obj | ");
  ASSERT_NE(b_row, std::string::npos) << result.out;
  double iou = 0, chamfer = 0, nc = 0;
  ASSERT_EQ(std::sscanf(result.out.c_str() + b_row,
                        "| b.obj | %lf | %lf | %lf |",
                        &iou,
                        &chamfer,
                        &nc),
            3);
  EXPECT_LT(iou, 0.9);
  EXPECT_NEAR(chamfer, 2.0, 0.05);
  EXPECT_GT(nc, 0.99);
  EXPECT_NE(result.out.find("| mean (2 meshes) |"), std::string::npos);
  const size_t mean_line = result.out.find("Chamfer-L2 (cm): ");
  ASSERT_NE(mean_line, std::string::npos) << result.out;
  double mean_chamfer = 0;
  ASSERT_EQ(std::sscanf(result.out.c_str() + mean_line,
                        "Chamfer-L2 (cm): %lf",
                        &mean_chamfer),
            1);
  EXPECT_NEAR(mean_chamfer, chamfer / 2, 1e-3);
  const std::string csv = ReadFileToString(JoinPath(dir, "table.csv"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4) << csv;
  EXPECT_NE(csv.find("\nb.obj,"), std::string::npos);
  EXPECT_NE(csv.find("\nmean,"), std::string::npos);

  // A GT mesh without counterpart: the error names the missing file.
  WriteMesh(JoinPath(dir, "gt/c.ply"), Sphere(0.3));
  const ToolRun missing =
      RunEval(dir, "--pred=pred --gt=gt --csv=missing.csv --num_samples=20000");
  ExpectOneErrorLineStartingWith(missing,
                                 "error: pred/c.ply: no predicted mesh");
  EXPECT_FALSE(fs::exists(JoinPath(dir, "missing.csv")));

  // --allow_missing: the two pairs that exist are scored (the same numbers
  // as without c.ply), and the output says what was skipped.
  const ToolRun allowed =
      RunEval(dir,
              "--pred=pred --gt=gt --csv=allowed.csv --num_samples=20000 "
              "--allow_missing");
  ASSERT_EQ(allowed.exit_status, 0) << allowed.err;
  EXPECT_NE(allowed.out.find("| mean (2 meshes) |"), std::string::npos)
      << allowed.out;
  EXPECT_NE(allowed.out.find("\nskipped 1 of 3 ground-truth meshes without a "
                             "prediction: c.ply\n"),
            std::string::npos)
      << allowed.out;
  EXPECT_EQ(allowed.out.substr(allowed.out.find("IoU: ")),
            result.out.substr(result.out.find("IoU: ")));
  EXPECT_EQ(ReadFileToString(JoinPath(dir, "allowed.csv")), csv);
  // No prediction at all: still an error.
  CreateDirectories(JoinPath(dir, "no_pred"));
  ExpectOneErrorLineStartingWith(
      RunEval(dir, "--pred=no_pred --gt=gt --allow_missing"),
      "error: no_pred: no prediction for any of the 3 ground-truth meshes");
}

TEST(EvalTool, HelpShowsTheUsageAndTheToolsFlagsFirst) {
  const ToolRun help = RunEval(MakeTestDir(), "--help");
  EXPECT_EQ(help.exit_status, 0) << help.err;
  EXPECT_EQ(help.out.rfind("pina_eval: Volumetric IoU", 0), 0u) << help.out;
  const size_t example = help.out.find("\nExample:\n  pina_eval --pred=");
  const size_t flags = help.out.find("\nFlags of pina_eval:\n");
  const size_t allow = help.out.find("  --allow_missing (bool, default false)");
  EXPECT_NE(example, std::string::npos) << help.out;
  EXPECT_LT(example, flags);
  EXPECT_LT(flags, allow);
  EXPECT_EQ(help.out.find("logtostderr"), std::string::npos) << help.out;
  // The libraries' flags are one --helpfull away.
  const ToolRun full = RunEval(MakeTestDir(), "--helpfull");
  EXPECT_EQ(full.exit_status, 0);
  EXPECT_NE(full.out.find("logtostderr"), std::string::npos);
  EXPECT_NE(full.out.find("allow_missing"), std::string::npos);
}

TEST(EvalTool, BadInputsFailWithOneLine) {
  const std::string dir = MakeTestDir();
  WriteMesh(JoinPath(dir, "sphere.ply"), Sphere(0.3));
  ExpectOneErrorLineStartingWith(
      RunEval(dir, "--pred=nope.ply --gt=sphere.ply"),
      "error: nope.ply: does not exist");
  TriangleMesh points_only;
  points_only.vertices = Sphere(0.3).vertices;
  WriteMesh(JoinPath(dir, "empty.ply"), points_only);
  ExpectOneErrorLineStartingWith(
      RunEval(dir, "--pred=sphere.ply --gt=empty.ply --csv=x.csv"),
      "error: empty.ply: the mesh has no triangles");
  std::ofstream(JoinPath(dir, "garbage.ply")) << "not a mesh\n";
  const ToolRun garbage =
      RunEval(dir, "--pred=garbage.ply --gt=sphere.ply --csv=x.csv");
  EXPECT_EQ(garbage.exit_status, 1);
  EXPECT_NE(garbage.err.find("garbage.ply"), std::string::npos) << garbage.err;
  EXPECT_EQ(std::count(garbage.err.begin(), garbage.err.end(), '\n'), 1);
  CreateDirectories(JoinPath(dir, "folder"));
  ExpectOneErrorLineStartingWith(RunEval(dir, "--pred=folder --gt=sphere.ply"),
                                 "error: sphere.ply: expected a folder");
  ExpectOneErrorLineStartingWith(RunEval(dir, "--gt=sphere.ply"),
                                 "error: --pred is required");
  EXPECT_FALSE(fs::exists(JoinPath(dir, "x.csv")));
}

// SCEN/ as pina_synth writes it, with the posed default body as the truth.
void WriteScenario(const std::string& dir) {
  CreateDirectories(JoinPath(dir, "gt/train"));
  CreateDirectories(JoinPath(dir, "gt/test"));
  PoseSequence truth;
  for (int i = 0; i < 2; ++i) {
    PoseVector pose = PoseVector::Zero();
    pose.segment<3>(3 * 16) = EulerXYZToAxisAngle(0, 0, -0.8 + 0.2 * i);
    truth.poses.push_back(pose);
    truth.translations.push_back(Eigen::Vector3d(0, 0, 0.05 * i));
  }
  truth.betas = Eigen::VectorXd::Zero(10);
  PoseSequence initial = truth;
  for (Eigen::Vector3d& t : initial.translations) t.x() += 0.04;
  WritePoseSequence(JoinPath(dir, "gt_poses.npz"), truth);
  WritePoseSequence(JoinPath(dir, "init_poses.npz"), initial);
  WritePoseSequence(JoinPath(dir, "gt/test_poses.npz"), truth);
  const BodyModel body = MakeDefaultBody();
  const BodyPoser poser(body, truth.betas);
  for (int i = 0; i < 2; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.ply", i);
    const TriangleMesh mesh =
        poser.PosedMesh(truth.poses[i], truth.translations[i]);
    WriteMesh(JoinPath(dir, std::string("gt/train/") + name), mesh);
    WriteMesh(JoinPath(dir, std::string("gt/test/") + name), mesh);
  }
  WriteMesh(JoinPath(dir, "gt/canonical.ply"),
            poser.PosedMesh(DaPose(), Eigen::Vector3d::Zero()));
  std::ofstream(JoinPath(dir, "seq.flags")) << "--depth_dir=depth\n";
}

TEST(BenchTool, WritesTheBaselineTable) {
  const std::string dir = MakeTestDir();
  WriteScenario(JoinPath(dir, "scenarios/tight_clean"));
  const ToolRun result =
      RunTool(PINA_BENCH_BINARY,
              dir,
              "--scenarios_dir=scenarios --output=out/table.md "
              "--num_samples=5000 --max_frames=1");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string table = ReadFileToString(JoinPath(dir, "out/table.md"));
  EXPECT_EQ(table, result.out);
  EXPECT_NE(table.find("| tight_clean | proxy body, true poses | train | 1 | "
                       "1.0000 | 0.000 | 1.0000 | 1.0000 |"),
            std::string::npos)
      << table;
  EXPECT_NE(table.find("| tight_clean | proxy body, initial poses | train | 1 "
                       "| 0."),
            std::string::npos)
      << table;
  const std::string csv = ReadFileToString(JoinPath(dir, "out/table.csv"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5) << csv;
  EXPECT_TRUE(fs::exists(JoinPath(dir, "out/pina_bench.log")));

  // OpenMP's threads wait passively unless the user chose otherwise: a tool
  // started without OMP_WAIT_POLICY sets it (re-executing itself), and its
  // log's first line records the policy.
  for (const auto& [environment, expected] :
       {std::pair<std::string, std::string>{"env -u OMP_WAIT_POLICY",
                                            "OMP_WAIT_POLICY=PASSIVE\n"},
        {"OMP_WAIT_POLICY=active", "OMP_WAIT_POLICY=active\n"}}) {
    const ToolRun run = RunTool(PINA_BENCH_BINARY,
                                dir,
                                "--scenarios_dir=scenarios --output=wait/t.md "
                                "--num_samples=1000 --max_frames=1",
                                environment);
    ASSERT_EQ(run.exit_status, 0) << run.err;
    const std::string log =
        ReadFileToString(JoinPath(dir, "wait/pina_bench.log"));
    EXPECT_EQ(log.rfind(expected, 0), 0u) << environment << ": " << log;
  }

  // No scenarios / an avatar folder without meshes: one-line errors.
  CreateDirectories(JoinPath(dir, "empty"));
  ExpectOneErrorLineStartingWith(
      RunTool(
          PINA_BENCH_BINARY, dir, "--scenarios_dir=empty --output=out/none.md"),
      "error: empty: no scenario folders");
  CreateDirectories(JoinPath(dir, "avatars"));
  const ToolRun no_meshes =
      RunTool(PINA_BENCH_BINARY,
              dir,
              "--scenarios_dir=scenarios --output=out/avatar.md "
              "--num_samples=2000 --max_frames=1 --avatar_dir=avatars");
  EXPECT_EQ(no_meshes.exit_status, 1);
  EXPECT_NE(
      no_meshes.err.find("error: avatar mesh 'avatars/tight_clean/meshes/train/"
                         "000000.ply' does not exist"),
      std::string::npos)
      << no_meshes.err;
  EXPECT_FALSE(fs::exists(JoinPath(dir, "out/avatar.md")));

  // --help: the tool's flags, then only the two shared flags it reads.
  const ToolRun help = RunTool(PINA_BENCH_BINARY, dir, "--help");
  EXPECT_EQ(help.exit_status, 0);
  const size_t own = help.out.find("\nFlags of pina_bench:\n");
  const size_t shared = help.out.find(
      "\nShared flags (pina_ceres/data/sequence_flags.cc):\n"
      "  --body_model (string, default \"\")");
  EXPECT_NE(own, std::string::npos) << help.out;
  EXPECT_LT(own, shared) << help.out;
  EXPECT_NE(help.out.find("  --frame_stride (int32, default 1)"),
            std::string::npos);
  EXPECT_EQ(help.out.find("--depth_dir"), std::string::npos) << help.out;
}

}  // namespace
}  // namespace pina
