#include "cameras.hpp"

#include "pcl_bridge.hpp"

#include <cmath>
#include <iomanip>
#include <ostream>

namespace pfh {

Eigen::Matrix3d camera_rotation(const pf_camera& c) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(c.rotation);
}

Eigen::Vector3d camera_centre(const pf_camera& c) {
  const Eigen::Vector3d t(c.translation[0], c.translation[1], c.translation[2]);
  return -(camera_rotation(c).transpose() * t);
}

size_t count_inside(const pf_camera& c, const std::vector<double>& pixels) {
  size_t n = 0;
  const double w = c.width, h = c.height;
  for (size_t i = 0; i + 1 < pixels.size(); i += 2) {
    const double x = pixels[i], y = pixels[i + 1];
    // NaN (behind the camera) fails every comparison.
    if (x >= 0.0 && x < w && y >= 0.0 && y < h) ++n;
  }
  return n;
}

std::vector<CameraReport> report_cameras(const pf::CameraSet& set, const pcl::PointCloud<pcl::PointXYZ>* cloud) {
  std::vector<CameraReport> out;
  const size_t n = set.size();
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    CameraReport r;
    r.index = i;
    r.name = set.image_path(i);
    r.camera = set.camera(i);
    r.centre = camera_centre(r.camera);
    if (cloud) r.points_inside = count_inside(r.camera, set.project(i, view_of(*cloud)));
    out.push_back(r);
  }
  return out;
}

void print_camera_reports(std::ostream& out, const std::string& path, const pf::CameraSet& set,
                          const std::vector<CameraReport>& reports, std::optional<size_t> cloud_size) {
  const auto flags = out.flags();
  const auto precision = out.precision();
  out << std::setprecision(10);
  out << path << ": " << reports.size() << " cameras\n";
  for (const std::string& w : set.warnings()) out << "warning: " << w << "\n";
  for (const CameraReport& r : reports) {
    const pf_camera& c = r.camera;
    out << "camera " << r.index << ": " << r.name << " " << c.width << "x" << c.height << " focal=(" << c.fx << ", "
        << c.fy << ") principal=(" << c.cx << ", " << c.cy << ") distortion="
        << pf::distortion_model_str(static_cast<uint32_t>(c.distortion_model)) << " centre=(" << r.centre.x() + 0.0
        << ", " << r.centre.y() + 0.0 << ", " << r.centre.z() + 0.0 << ")";  // + 0.0: no "-0"
    if (r.points_inside && cloud_size) out << " inside=" << *r.points_inside << "/" << *cloud_size;
    out << "\n";
  }
  out.flags(flags);
  out.precision(precision);
}

}  // namespace pfh
