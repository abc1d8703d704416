// compare.hpp: photofuse (through the C ABI) against PCL's scale ICP on the same clouds,
// measured the same way. Shared by `photofuse_host compare-icp` and tests/e2e_registration.
#ifndef PHOTOFUSE_HOST_COMPARE_HPP
#define PHOTOFUSE_HOST_COMPARE_HPP

#include <photofuse.h>

#include <Eigen/Core>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>

namespace pfh {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

struct CompareOptions {
  /// photofuse: run its coarse search (default) or start from the identity (--no-coarse).
  bool coarse = true;
  /// Iteration cap for both methods; 0: photofuse's default (pf_icp_params_default) and
  /// `pcl_default_iterations` for PCL.
  uint32_t max_iterations = 0;
  uint32_t pcl_default_iterations = 50;
  /// PCL's max correspondence distance as a fraction of the target's bounding-box diagonal.
  double pcl_max_correspondence_fraction = 0.1;
  /// PCL's transformation epsilon (squared translation change of one iteration, and the
  /// matching rotation threshold; PCL's own default is 0 = off).
  double pcl_transformation_epsilon = 1e-10;
  /// The shared metric: a source point is an inlier when its nearest target point (after
  /// the estimated transform) is within this fraction of the target's diagonal.
  double inlier_fraction_of_diagonal = 0.02;
  /// A start for both methods (photofuse then skips its coarse search; PCL starts there
  /// instead of its centroid/RMS guess), so that both refine from the same pose.
  std::optional<pf_similarity> initial;
  /// Ground truth target_from_source, for the error figures.
  std::optional<pf_similarity> ground_truth;
};

/// The shared metric, computed by the host with a pcl::KdTreeFLANN on the target.
struct Accuracy {
  double rmse = 0;             // over inliers, target units
  double inlier_fraction = 0;  // inliers / source points
  size_t inliers = 0;
};

/// Errors against the ground truth.
struct GtError {
  double rotation_deg = 0;     // angle of R_est R_gt^T
  double scale_pct = 0;        // |s_est / s_gt - 1| * 100
  double translation_pct = 0;  // |T_est(c) - T_gt(c)| / target diagonal * 100, c = source centroid
};

struct MethodResult {
  std::string name;
  bool ok = false;
  std::string error;  // when !ok
  double seconds = 0;
  pf_similarity target_from_source{};
  uint32_t iterations = 0;
  std::string stop;  // why it stopped, in the method's own terms
  Accuracy accuracy;
  std::optional<GtError> gt;
};

struct CompareResult {
  size_t source_points = 0;
  size_t target_points = 0;
  double target_diagonal = 0;
  Eigen::Vector3d source_centroid = Eigen::Vector3d::Zero();
  pf_similarity pcl_start{};  // PCL's initial guess (centroids + RMS radii, identity rotation)
  MethodResult photofuse;
  MethodResult pcl;
};

/// Runs both methods and measures both. Never throws for a failing registration (the
/// method's `ok` is false and `error` says why); throws std::runtime_error for empty clouds.
CompareResult compare_icp(const Cloud::ConstPtr& source, const Cloud::ConstPtr& target, const CompareOptions& options);

/// A human-readable report, one block per method.
void print_comparison(std::ostream& out, const CompareResult& r);

/// PCL's start pose: source centroid onto target centroid, scale = RMS radius of the target
/// about its centroid over that of the source, identity rotation.
pf_similarity centroid_rms_guess(const Cloud& source, const Cloud& target);

double bbox_diagonal(const Cloud& cloud);
Eigen::Vector3d centroid(const Cloud& cloud);

/// The shared metric for `target_from_source` (see CompareOptions::inlier_fraction_of_diagonal).
Accuracy evaluate(const Cloud& source, const Cloud& target, const pf_similarity& target_from_source,
                  double inlier_distance);

GtError gt_error(const pf_similarity& estimate, const pf_similarity& truth, const Eigen::Vector3d& source_centroid,
                 double target_diagonal);

/// Loads a PLY with pcl::io::loadPLYFile<pcl::PointXYZ>; drops non-finite points (and says
/// so on stderr). Throws std::runtime_error naming the file.
Cloud::Ptr load_ply(const std::string& path);

/// The transform JSON photofuse's CLI writes: {"scale": s, "rotation": [[..],[..],[..]],
/// "translation": [x, y, z], ...}; other members are ignored. Throws std::runtime_error
/// naming the file and the problem.
pf_similarity read_similarity_json(const std::string& path);
pf_similarity parse_similarity_json(const std::string& text, const std::string& what = "JSON");
/// Writes the same format (maps, scale, rotation, translation, matrix), full precision.
void write_similarity_json(const std::string& path, const pf_similarity& target_from_source);

}  // namespace pfh

#endif  // PHOTOFUSE_HOST_COMPARE_HPP
