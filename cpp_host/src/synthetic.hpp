// synthetic.hpp: a seeded registration problem with a known answer.
//
// The surface: an ellipsoid (semi-axes 1, 0.72, 0.5) with Gaussian bumps along random
// directions, so that no rotation maps it onto itself. The target samples all of it; the
// source samples a cap covering `overlap` of the directions, adds Gaussian noise and uniform
// outliers, and is moved by a known similarity (small scale, a rotation, a large offset).
#ifndef PHOTOFUSE_HOST_SYNTHETIC_HPP
#define PHOTOFUSE_HOST_SYNTHETIC_HPP

#include "compare.hpp"

#include <cstdint>
#include <string>

namespace pfh {

struct SyntheticOptions {
  uint32_t seed = 20240613;
  size_t target_points = 20000;
  size_t source_points = 5000;
  double overlap = 0.7;             // fraction of the sphere of directions the source covers
  double noise_fraction = 0.003;    // Gaussian sigma per coordinate, of the target diagonal
  double outlier_fraction = 0.05;   // of the source points, uniform in its bounding box
  double source_scale = 0.37;       // source_from_target scale
  double rotation_deg = 40.0;       // source_from_target rotation angle (axis from the seed)
  Eigen::Vector3d translation{12.5, -7.25, 30.0};  // source_from_target offset
};

struct SyntheticCase {
  Cloud::Ptr target;
  Cloud::Ptr source;
  pf_similarity target_from_source;  // the ground truth
};

SyntheticCase make_synthetic(const SyntheticOptions& options);

/// Writes <dir>/<prefix>target.ply, <prefix>source.ply (binary PLY) and <prefix>gt.json.
void write_synthetic(const SyntheticCase& c, const std::string& dir, const std::string& prefix);

}  // namespace pfh

#endif  // PHOTOFUSE_HOST_SYNTHETIC_HPP
