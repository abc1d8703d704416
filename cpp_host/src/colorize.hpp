// colorize.hpp: colour projection through the C ABI: a PLY mesh (or cloud) loaded with PCL,
// photos loaded with OpenCV (cv::imread, BGR8) and handed to pf_photo_set_add_image as
// pf_image_view without a copy on this side, pf_project_colors, and a coloured PLY written
// with PCL. Used by `photofuse_host colorize` and the colorize_synthetic test.
#ifndef PHOTOFUSE_HOST_COLORIZE_HPP
#define PHOTOFUSE_HOST_COLORIZE_HPP

#include "photofuse.hpp"

#include <opencv2/core.hpp>
#include <pcl/PolygonMesh.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace pfh {

/// A mesh as the projection takes it: vertices and triangles (3 indices each; empty for a cloud).
struct ColorizeMesh {
  pcl::PointCloud<pcl::PointXYZ>::Ptr vertices;
  std::vector<uint32_t> triangles;
};

/// Loads a PLY (mesh or cloud) with pcl::io::loadPLYFile into a PolygonMesh; polygons with more
/// than three vertices are split into fans. Throws std::runtime_error naming the file.
ColorizeMesh load_colorize_mesh(const std::string& path);

/// cv::imread(IMREAD_COLOR) of each camera's image: DIR / the file name the camera set gives.
/// Throws std::runtime_error naming the file that cannot be read.
std::vector<cv::Mat> load_photos(const pf::CameraSet& cameras, const std::string& image_dir);

/// The photo set of `images` (image i for camera i), each passed as a pf_image_view of the Mat.
pf::PhotoSet make_photo_set(const pf::CameraSet& cameras, const std::vector<cv::Mat>& images);

struct ColorizeResult {
  pf::ColorField field;
  size_t photos = 0;
  size_t seen = 0;  // points with n_photos > 0
};

/// pf_project_colors on the mesh (normals estimated by the library: mesh normals from the faces).
ColorizeResult colorize(const ColorizeMesh& mesh, const pf::PhotoSet& photos,
                        const pf_projection_params* params = nullptr);

/// The coloured vertices as PointXYZRGB (0..1 scaled to 0..255, rounded; unseen points black).
pcl::PointCloud<pcl::PointXYZRGB>::Ptr coloured_cloud(const ColorizeMesh& mesh, const ColorizeResult& r);

/// Writes the coloured mesh (binary PLY; a cloud when there are no triangles). Throws on failure.
void write_coloured_ply(const std::string& path, const ColorizeMesh& mesh, const ColorizeResult& r);

/// The `colorize` subcommand's summary line:
///   colorized N vertices (F faces) from P photos: S seen, U unseen
void print_colorize_summary(std::ostream& out, const ColorizeMesh& mesh, const ColorizeResult& r);

/// One line: the correction mode and the mean displacement it applied over the seen points.
void print_correction_summary(std::ostream& out, const pf_projection_params& params, const ColorizeResult& r);

}  // namespace pfh

#endif  // PHOTOFUSE_HOST_COLORIZE_HPP
