#include "synthetic.hpp"

#include "pcl_bridge.hpp"

#include <pcl/io/ply_io.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

namespace pfh {

namespace {

struct Bump {
  Eigen::Vector3d direction;
  double amplitude;
  double sigma_rad;
};

Eigen::Vector3d random_direction(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = Eigen::Vector3d(n(rng), n(rng), n(rng));
  } while (v.norm() < 1e-9);
  return v.normalized();
}

// The surface point in direction u (unit): ellipsoid radius times (1 + bumps).
Eigen::Vector3d surface_point(const Eigen::Vector3d& u, const std::vector<Bump>& bumps) {
  const Eigen::Vector3d axes(1.0, 0.72, 0.5);
  const double rho = 1.0 / std::sqrt((u.array() / axes.array()).square().sum());
  double f = 1.0;
  for (const Bump& b : bumps) {
    const double angle = std::acos(std::clamp(u.dot(b.direction), -1.0, 1.0));
    f += b.amplitude * std::exp(-0.5 * angle * angle / (b.sigma_rad * b.sigma_rad));
  }
  return rho * f * u;
}

pcl::PointXYZ to_pcl(const Eigen::Vector3d& p) {
  return pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
}

void finish(Cloud& c) {
  c.width = static_cast<uint32_t>(c.points.size());
  c.height = 1;
  c.is_dense = true;
}

}  // namespace

SyntheticCase make_synthetic(const SyntheticOptions& o) {
  if (!(o.overlap > 0 && o.overlap <= 1)) throw std::invalid_argument("make_synthetic: overlap must be in (0, 1]");
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);

  std::vector<Bump> bumps;
  for (int k = 0; k < 6; ++k)
    bumps.push_back(Bump{random_direction(rng), 0.08 + 0.14 * uni(rng), 0.25 + 0.2 * uni(rng)});

  SyntheticCase c;
  c.target.reset(new Cloud);
  c.source.reset(new Cloud);
  for (size_t i = 0; i < o.target_points; ++i) c.target->points.push_back(to_pcl(surface_point(random_direction(rng), bumps)));
  finish(*c.target);
  const double diag = bbox_diagonal(*c.target);

  // source_from_target, then the surface samples of the cap, in the target frame.
  const Eigen::Vector3d axis = random_direction(rng);
  const Eigen::Matrix3d r = Eigen::AngleAxisd(o.rotation_deg * M_PI / 180.0, axis).toRotationMatrix();
  const pf_similarity source_from_target = make_similarity(o.source_scale, r, o.translation);
  c.target_from_source = inverse(source_from_target);

  // A cap {u : u . cap_axis > h} covers (1 - h) / 2 of the sphere.
  const Eigen::Vector3d cap_axis = random_direction(rng);
  const double h = 1.0 - 2.0 * o.overlap;
  const size_t n_outliers = static_cast<size_t>(std::llround(o.outlier_fraction * static_cast<double>(o.source_points)));
  const size_t n_surface = o.source_points - n_outliers;
  std::normal_distribution<double> noise(0.0, o.noise_fraction * diag);
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(o.source_points);
  while (pts.size() < n_surface) {
    const Eigen::Vector3d u = random_direction(rng);
    if (u.dot(cap_axis) <= h) continue;
    const Eigen::Vector3d p = surface_point(u, bumps) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    pts.push_back(apply(source_from_target, p));
  }
  Eigen::Vector3d lo = pts[0], hi = pts[0];
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3d pad = 0.05 * (hi - lo);
  lo -= pad;
  hi += pad;
  for (size_t i = 0; i < n_outliers; ++i) {
    const Eigen::Vector3d a(uni(rng), uni(rng), uni(rng));
    pts.push_back(lo + a.cwiseProduct(hi - lo));
  }
  std::shuffle(pts.begin(), pts.end(), rng);
  for (const auto& p : pts) c.source->points.push_back(to_pcl(p));
  finish(*c.source);
  return c;
}

void write_synthetic(const SyntheticCase& c, const std::string& dir, const std::string& prefix) {
  const std::string base = dir.empty() ? prefix : dir + "/" + prefix;
  // What pcl::io::savePLYFileBinary writes, minus its `camera` element (use_camera = false):
  // plain binary x/y/z vertex files that any PLY reader takes, photofuse's included.
  pcl::PLYWriter writer;
  for (const auto& [name, cloud] : {std::pair{"target.ply", c.target}, std::pair{"source.ply", c.source}})
    if (writer.write<pcl::PointXYZ>(base + name, *cloud, /*binary=*/true, /*use_camera=*/false) < 0)
      throw std::runtime_error(base + name + ": pcl::PLYWriter::write (binary) failed");
  write_similarity_json(base + "gt.json", c.target_from_source);
}

}  // namespace pfh
