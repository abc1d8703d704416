#include "colorize.hpp"

#include "cv_bridge.hpp"

#include <opencv2/imgcodecs.hpp>
#include <pcl/conversions.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <ostream>
#include <stdexcept>

namespace pfh {

ColorizeMesh load_colorize_mesh(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": cannot open (no such file)");
  pcl::PolygonMesh mesh;
  if (pcl::io::loadPLYFile(path, mesh) < 0) throw std::runtime_error(path + ": cannot read the PLY");
  ColorizeMesh out;
  out.vertices.reset(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::fromPCLPointCloud2(mesh.cloud, *out.vertices);
  if (out.vertices->empty()) throw std::runtime_error(path + ": no vertices");
  for (size_t f = 0; f < mesh.polygons.size(); ++f) {
    const auto& v = mesh.polygons[f].vertices;  // pcl::Indices (signed)
    if (v.size() < 3) throw std::runtime_error(path + ": face " + std::to_string(f) + " has fewer than 3 vertices");
    for (const auto i : v)
      if (i < 0) throw std::runtime_error(path + ": face " + std::to_string(f) + " has a negative vertex index");
    for (size_t k = 1; k + 1 < v.size(); ++k) {
      out.triangles.push_back(static_cast<uint32_t>(v[0]));
      out.triangles.push_back(static_cast<uint32_t>(v[k]));
      out.triangles.push_back(static_cast<uint32_t>(v[k + 1]));
    }
  }
  return out;
}

std::vector<cv::Mat> load_photos(const pf::CameraSet& cameras, const std::string& image_dir) {
  std::vector<cv::Mat> images;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const std::filesystem::path name = std::filesystem::path(cameras.image_path(i)).filename();
    const std::string file = (std::filesystem::path(image_dir) / name).string();
    cv::Mat m = cv::imread(file, cv::IMREAD_COLOR);
    if (m.empty()) throw std::runtime_error(file + ": cannot read the image (camera " + std::to_string(i) + ")");
    images.push_back(std::move(m));
  }
  return images;
}

pf::PhotoSet make_photo_set(const pf::CameraSet& cameras, const std::vector<cv::Mat>& images) {
  pf::PhotoSet photos;
  for (size_t i = 0; i < images.size(); ++i) photos.add_image(cameras, i, pf_view_of(images[i]));
  return photos;
}

ColorizeResult colorize(const ColorizeMesh& mesh, const pf::PhotoSet& photos, const pf_projection_params* params) {
  const pf_points points{&mesh.vertices->points[0].x, mesh.vertices->size(), sizeof(pcl::PointXYZ),
                         PF_SCALAR_TYPE_F32};
  ColorizeResult r;
  r.field = pf::project_colors(points, photos, mesh.triangles.empty() ? nullptr : mesh.triangles.data(),
                               mesh.triangles.size() / 3, nullptr, params);
  r.photos = photos.size();
  r.seen = static_cast<size_t>(std::count_if(r.field.n_photos.begin(), r.field.n_photos.end(),
                                             [](uint16_t n) { return n > 0; }));
  return r;
}

pcl::PointCloud<pcl::PointXYZRGB>::Ptr coloured_cloud(const ColorizeMesh& mesh, const ColorizeResult& r) {
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZRGB>);
  cloud->resize(mesh.vertices->size());
  auto byte = [](float v) {
    return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f));
  };
  for (size_t i = 0; i < cloud->size(); ++i) {
    pcl::PointXYZRGB& p = (*cloud)[i];
    const pcl::PointXYZ& q = (*mesh.vertices)[i];
    p.x = q.x;
    p.y = q.y;
    p.z = q.z;
    p.r = byte(r.field.rgb[3 * i]);
    p.g = byte(r.field.rgb[3 * i + 1]);
    p.b = byte(r.field.rgb[3 * i + 2]);
  }
  return cloud;
}

void write_coloured_ply(const std::string& path, const ColorizeMesh& mesh, const ColorizeResult& r) {
  const pcl::PointCloud<pcl::PointXYZRGB>::Ptr cloud = coloured_cloud(mesh, r);
  int rc = 0;
  if (mesh.triangles.empty()) {
    rc = pcl::io::savePLYFileBinary(path, *cloud);
  } else {
    pcl::PolygonMesh out;
    pcl::toPCLPointCloud2(*cloud, out.cloud);
    for (size_t f = 0; f + 2 < mesh.triangles.size(); f += 3) {
      pcl::Vertices v;
      for (size_t k = 0; k < 3; ++k) v.vertices.push_back(static_cast<pcl::index_t>(mesh.triangles[f + k]));
      out.polygons.push_back(std::move(v));
    }
    rc = pcl::io::savePLYFileBinary(path, out);
  }
  if (rc < 0) throw std::runtime_error(path + ": cannot write the PLY");
}

void print_colorize_summary(std::ostream& out, const ColorizeMesh& mesh, const ColorizeResult& r) {
  const size_t n = mesh.vertices->size();
  out << "colorized " << n << " vertices (" << mesh.triangles.size() / 3 << " faces) from " << r.photos
      << " photos: " << r.seen << " seen, " << n - r.seen << " unseen\n";
}

void print_correction_summary(std::ostream& out, const pf_projection_params& params, const ColorizeResult& r) {
  const char* mode = params.correction_mode == PF_CORRECTION_MODE_PAPER       ? "paper"
                     : params.correction_mode == PF_CORRECTION_MODE_CONSENSUS ? "consensus"
                                                                              : "off";
  double sum = 0.0;
  for (size_t i = 0; i < r.field.n_photos.size(); ++i)
    if (r.field.n_photos[i] > 0) sum += r.field.displacement_px[i];
  out << "correction " << mode << ": mean displacement " << (r.seen > 0 ? sum / static_cast<double>(r.seen) : 0.0)
      << " px\n";
}

}  // namespace pfh
