// Command-line flags for an RGB-D sequence, shared by the tools that read one
// (pina_prepare, and later the fitting tools). Library users fill
// SequenceOptions directly and need no gflags.
//
// Flags (all usable in a --flagfile; relative paths written in a flagfile
// resolve against the flagfile's folder, those given on the command line
// against the working folder):
//   --depth_dir --mask_dir --color_dir --color_intrinsics --depth_to_color
//   --depth_scale --intrinsics | --fx --fy --cx --cy
//   --first_frame --last_frame --frame_stride --min_depth --max_depth
//   --init_poses
//   --body_model --voxel_size --outlier_mean_k --outlier_stddev
//   --normal_neighbors
// Every tool links pina_ceres and so registers these flags: a tool must not
// define flags of these names itself (gflags aborts on a duplicate); use the
// DECLARE_* below. Tools define their own --output_dir;
// SequenceOptionsFromFlags picks it up when it exists.
#ifndef PINA_CERES_DATA_SEQUENCE_FLAGS_H_
#define PINA_CERES_DATA_SEQUENCE_FLAGS_H_

#include <gflags/gflags.h>

#include <Eigen/Geometry>
#include <string>

#include "pina_ceres/data/sequence.h"

DECLARE_string(depth_dir);
DECLARE_string(mask_dir);
DECLARE_string(color_dir);
DECLARE_string(color_intrinsics);
DECLARE_string(depth_to_color);
DECLARE_double(depth_scale);
DECLARE_string(intrinsics);
DECLARE_double(fx);
DECLARE_double(fy);
DECLARE_double(cx);
DECLARE_double(cy);
DECLARE_int32(first_frame);
DECLARE_int32(last_frame);
DECLARE_int32(frame_stride);
DECLARE_double(min_depth);
DECLARE_double(max_depth);
DECLARE_string(init_poses);
DECLARE_string(body_model);
DECLARE_double(voxel_size);
DECLARE_int32(outlier_mean_k);
DECLARE_double(outlier_stddev);
DECLARE_int32(normal_neighbors);
DECLARE_string(cam_from_world);

namespace pina {

// SequenceOptions from the flags above (after gflags parsed the command line),
// paths resolved with ResolveFlagPath; output_dir from the tool's --output_dir
// when defined.
SequenceOptions SequenceOptionsFromFlags();

// The value of the string flag `flag_name` (which must exist), resolved against
// the folder of the --flagfile when the flagfile sets it to this value (so
// `--depth_dir=depth` in /data/seq/seq.flags means /data/seq/depth), otherwise
// unchanged.
std::string ResolveFlagPath(const std::string& flag_name);

// --cam_from_world (12 comma-separated values, [R | t] row by row, R a
// rotation) into `cam_from_world`; false, leaving it unchanged, when the flag
// is empty (tools then use pina_synth's camera). InputError for anything else.
bool CamFromWorldFromFlags(Eigen::Isometry3d* cam_from_world);

}  // namespace pina

#endif  // PINA_CERES_DATA_SEQUENCE_FLAGS_H_
