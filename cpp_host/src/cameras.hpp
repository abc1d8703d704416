// cameras.hpp: a camera file (COLMAP, Bundler, MeshLab) through the C ABI's pf_camera_set, with
// an optional PCL cloud projected into every image. Used by `photofuse_host cameras` and the
// cameras_colmap test.
#ifndef PHOTOFUSE_HOST_CAMERAS_HPP
#define PHOTOFUSE_HOST_CAMERAS_HPP

#include "photofuse.hpp"

#include <Eigen/Core>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

namespace pfh {

/// camera_from_world rotation of a camera (pf_camera::rotation is row-major).
Eigen::Matrix3d camera_rotation(const pf_camera& c);
/// The camera centre in world coordinates, C = -R^T t.
Eigen::Vector3d camera_centre(const pf_camera& c);

/// How many of the pixels (x, y pairs, NaN for points behind the camera) fall inside the image,
/// [0, width) x [0, height) in the internal convention (top-left origin).
size_t count_inside(const pf_camera& c, const std::vector<double>& pixels);

struct CameraReport {
  size_t index = 0;
  std::string name;
  pf_camera camera{};
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  std::optional<size_t> points_inside;  // with a cloud
};

/// One report per camera; with `cloud`, how many of its points project inside each image.
/// Throws pf::Error when a pf_ call fails.
std::vector<CameraReport> report_cameras(const pf::CameraSet& set,
                                         const pcl::PointCloud<pcl::PointXYZ>* cloud = nullptr);

/// The `cameras` subcommand's text: the count, the warnings, then a line per camera:
///   camera I: NAME WxH focal=(FX, FY) principal=(CX, CY) distortion=MODEL centre=(X, Y, Z) [inside=K/N]
void print_camera_reports(std::ostream& out, const std::string& path, const pf::CameraSet& set,
                          const std::vector<CameraReport>& reports, std::optional<size_t> cloud_size);

}  // namespace pfh

#endif  // PHOTOFUSE_HOST_CAMERAS_HPP
