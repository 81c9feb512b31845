// Meshes (scans or ground-truth meshes, one per frame) as observations for
// pose initialisation (pina_init --mesh_dir): area-uniform samples of each
// whole surface, which BodyFitter fits with a two-way surface distance
// (FrameObservation::whole_surface), and the folder of mesh files they come
// from.
//
// Meshes are in metres (or scaled to metres with `scale`) in a world whose up
// direction is +y, like the body model (SMPL's convention); the fitter takes
// the world's up from its camera's -y, so mesh observations are fitted with a
// camera whose -y is world +y (pina_init uses SyntheticCamFromWorld).
#ifndef PINA_CERES_INIT_MESH_OBSERVATION_H_
#define PINA_CERES_INIT_MESH_OBSERVATION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/init/frame_observation.h"

namespace pina {

// `mesh` as a whole-surface observation: `max_points` points drawn uniformly
// over its area (deterministic for `seed`), no mask, no keypoints. A mesh
// without surface (no faces, or zero area) gives an unusable observation
// (UnusableFrameObservation) whose skip_reason says so. `name` is for
// messages (the file).
FrameObservation MeshObservation(const std::string& name,
                                 const TriangleMesh& mesh,
                                 int max_points,
                                 uint64_t seed);

struct MeshSequenceOptions {
  std::string mesh_dir;  // *.ply and *.obj, one mesh per frame.
  double scale = 1.0;    // Metres per mesh unit (0.001 for millimetres).
  // Frames [first_frame, last_frame] (positions in the sorted file list; -1:
  // the last one), every frame_stride-th, as for depth sequences.
  int first_frame = 0;
  int last_frame = -1;
  int frame_stride = 1;
  // Optional .npz of starting poses (ReadPoseSequence): one row per selected
  // frame or one per mesh file.
  std::string init_poses_path;
};

struct MeshFrame {
  // The frame number of the outputs (OUT/meshes/NNNNNN.ply): the file's stem
  // when every stem in the folder is a number (000012.ply -> 12), otherwise
  // the file's position in the sorted list.
  int index = 0;
  std::string path;
};

struct MeshSequence {
  MeshSequenceOptions options;
  int num_mesh_files = 0;
  std::vector<MeshFrame> frames;  // The selected frames, in order.
  PoseSequence initial_poses;     // Empty without init_poses_path.
};

// Lists and checks the folder: it exists and has .ply/.obj files (extension
// case-insensitive); files are sorted by name, or by number when every stem is
// a number (then "2.ply" comes before "10.ply"); two files of the same number
// (000001.ply and 000001.obj, or 1.ply and 01.ply) are an error, since their
// outputs would share a name; the frame range selects at least one file; the
// scale is finite and positive; initial poses have one row per selected frame
// or per file. Meshes are not read here (LoadMeshObservations). Throws
// InputError with a one-line message naming the folder or file.
MeshSequence OpenMeshSequence(const MeshSequenceOptions& options);

// Every selected mesh read (in parallel), scaled to metres and sampled with
// MeshObservation (seed 1 + frame index). A file that cannot be read is an
// InputError naming it; a mesh without surface is an unusable frame, which
// BodyFitter::Fit skips, reports and marks invalid (like an empty depth
// frame); InputError when no selected mesh has a surface.
std::vector<FrameObservation> LoadMeshObservations(const MeshSequence& sequence,
                                                   int max_points);

}  // namespace pina

#endif  // PINA_CERES_INIT_MESH_OBSERVATION_H_
