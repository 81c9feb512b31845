// The known albedo of a synthetic clothed subject (synth/clothed_subject.h):
// a procedural colour per canonical mesh vertex, so that pina_synth's colour
// images have ground truth. Defined on the canonical (Da-pose) surface from a
// vertex's position and its body part (the joint with the largest skinning
// weight), so it moves with the clothing in every pose:
//   - head and neck: skin tone, with dark eyes and a red mouth on the face;
//     hair (dark brown, fine strands) on the top and back of the head;
//   - torso, collar and upper arms: a shirt with horizontal navy and white
//     stripes (6 cm period) and a printed yellow disc in a red ring on the
//     chest;
//   - forearms and hands: skin;
//   - a skirt, dress or jacket hem (from its top down to its hem): a red
//     tartan (5 cm checks with green lines); legs below a skirt or dress:
//     skin; without one: denim trousers with fine horizontal ribs;
//   - feet: dark shoes with a white sole.
// Colours are display values in [0, 1] (what a colour camera records; no
// shading is applied when rendering them).
#ifndef PINA_CERES_SYNTH_SUBJECT_ALBEDO_H_
#define PINA_CERES_SYNTH_SUBJECT_ALBEDO_H_

#include <Eigen/Core>
#include <vector>

#include "pina_ceres/synth/clothed_subject.h"

namespace pina {

// One colour per vertex of subject.canonical_mesh() (and of every PosedMesh,
// which keeps its vertex order).
std::vector<Eigen::Vector3f> SubjectAlbedo(const ClothedSubject& subject);

}  // namespace pina

#endif  // PINA_CERES_SYNTH_SUBJECT_ALBEDO_H_
