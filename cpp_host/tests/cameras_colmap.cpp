// The camera-set C ABI on a COLMAP text model written here by hand: PINHOLE cameras with known
// poses. Camera fields, projections against the pinhole formula computed here
// (x = fx X/Z + cx, y = fy Y/Z + cy with [X Y Z] = R P + t) to 1e-9 px, NaN behind the camera,
// pf_camera_set_transform, the host's camera report, and the error paths (a missing folder is
// PF_STATUS_IO naming it). Leaves cameras_colmap_model/ and cameras_points.ply in the working
// directory for the `photofuse_host cameras` tests.
#include "cameras.hpp"
#include "pcl_bridge.hpp"
#include "photofuse.hpp"
#include "test_util.hpp"

#include <Eigen/Geometry>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <string>
#include <vector>

namespace {

struct TestCamera {
  std::string name;
  uint32_t width, height;
  double fx, fy, cx, cy;
  Eigen::Quaterniond q;  // camera_from_world, Hamilton, normalised
  Eigen::Vector3d t;
  Eigen::Matrix3d R() const { return q.toRotationMatrix(); }
};

// Each camera sees the origin straight ahead at depth t.z (its camera-space point is t), and
// the grid below fits in every image.
std::vector<TestCamera> test_cameras() {
  return {
      {"cam_a.png", 640, 480, 700.0, 690.0, 322.5, 237.25, Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2).normalized(),
       Eigen::Vector3d(0.1, -0.2, 5.0)},
      {"sub dir/cam b.jpg", 1024, 768, 900.0, 905.0, 510.0, 390.5,
       Eigen::Quaterniond(0.2, 0.8, 0.1, -0.4).normalized(), Eigen::Vector3d(-0.3, 0.15, 6.0)},
      {"cam_c.png", 800, 600, 750.0, 750.0, 400.0, 300.0, Eigen::Quaterniond(-0.5, 0.5, 0.5, 0.5).normalized(),
       Eigen::Vector3d(0.0, 0.0, 4.5)},
  };
}

std::vector<Eigen::Vector3d> grid() {
  std::vector<Eigen::Vector3d> g;
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j)
      for (int k = -1; k <= 1; ++k) g.emplace_back(0.5 * i, 0.45 * j, 0.4 * k);
  return g;
}

/// The pinhole formula, NaN when the point is not in front.
Eigen::Vector2d pinhole(const TestCamera& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d x = c.R() * p + c.t;
  if (!(x.z() > 0)) return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  return {c.fx * x.x() / x.z() + c.cx, c.fy * x.y() / x.z() + c.cy};
}

void write_model(const std::string& dir, const std::vector<TestCamera>& cams, const std::vector<Eigen::Vector3d>& pts) {
  std::filesystem::create_directories(dir);
  std::ofstream c(dir + "/cameras.txt"), im(dir + "/images.txt"), p(dir + "/points3D.txt");
  for (std::ofstream* f : {&c, &im, &p}) *f << std::setprecision(17);
  c << "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
  im << "# Image list with two lines of data per image:\n"
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
  p << "# 3D point list with one line of data per point:\n"
       "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
  for (size_t i = 0; i < cams.size(); ++i) {
    const TestCamera& k = cams[i];
    c << i + 1 << " PINHOLE " << k.width << " " << k.height << " " << k.fx << " " << k.fy << " " << k.cx << " " << k.cy
      << "\n";
    im << i + 1 << " " << k.q.w() << " " << k.q.x() << " " << k.q.y() << " " << k.q.z() << " " << k.t.x() << " "
       << k.t.y() << " " << k.t.z() << " " << i + 1 << " " << k.name << "\n";
    for (size_t j = 0; j < pts.size(); ++j) {
      const Eigen::Vector2d px = pinhole(k, pts[j]);
      im << (j ? " " : "") << px.x() << " " << px.y() << " " << j + 1;
    }
    im << "\n";
  }
  for (size_t j = 0; j < pts.size(); ++j) {
    p << j + 1 << " " << pts[j].x() << " " << pts[j].y() << " " << pts[j].z() << " 200 100 50 0";
    for (size_t i = 0; i < cams.size(); ++i) p << " " << i + 1 << " " << j;
    p << "\n";
  }
}

std::string last() { return pf_last_error_message(); }

bool near(double a, double b, double tol) { return std::abs(a - b) <= tol; }

}  // namespace

int main() {
  const std::vector<TestCamera> cams = test_cameras();
  const std::vector<Eigen::Vector3d> g = grid();
  const std::string model = "cameras_colmap_model";
  write_model(model, cams, {g.front(), g.back()});

  // The cloud for `photofuse_host cameras --points`: the grid, inside every image.
  pcl::PointCloud<pcl::PointXYZ> grid_cloud;
  for (const auto& p : g) grid_cloud.push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
  REQUIRE(pcl::PLYWriter().write("cameras_points.ply", grid_cloud, /*binary=*/false, /*use_camera=*/false) == 0,
          "cannot write cameras_points.ply");

  pf::CameraSet set = pf::CameraSet::load(model);
  REQUIRE(set.size() == cams.size(), "size " << set.size());
  EXPECT(set.warnings().empty(), "warnings: " << (set.warnings().empty() ? "" : set.warnings()[0]));
  EXPECT(last().empty(), "message after success `" << last() << "`");

  // The points: the grid, one point behind camera 0 and one in front of it but outside its image.
  std::vector<Eigen::Vector3d> pts = g;
  const Eigen::Matrix3d R0 = cams[0].R();
  pts.push_back(R0.transpose() * (Eigen::Vector3d(0, 0, -2) - cams[0].t));  // camera 0 coordinates (0, 0, -2)
  pts.push_back(R0.transpose() * (Eigen::Vector3d(5, 0, 5) - cams[0].t));   // x = fx + cx > width
  std::vector<double> xyz;
  for (const auto& p : pts) xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
  const pf_points view = pf::points_view(xyz.data(), pts.size());

  for (size_t i = 0; i < cams.size(); ++i) {
    const TestCamera& k = cams[i];
    const pf_camera c = set.camera(i);
    EXPECT(c.width == k.width && c.height == k.height, "camera " << i << ": " << c.width << "x" << c.height);
    EXPECT(c.fx == k.fx && c.fy == k.fy && c.cx == k.cx && c.cy == k.cy,
           "camera " << i << ": " << c.fx << " " << c.fy << " " << c.cx << " " << c.cy);
    EXPECT(c.distortion_model == PF_DISTORTION_MODEL_NONE, "camera " << i << ": model " << c.distortion_model);
    EXPECT(c.distortion[0] == 0 && c.distortion[1] == 0 && c.distortion[2] == 0 && c.distortion[3] == 0,
           "camera " << i << ": PINHOLE has no distortion");
    const Eigen::Matrix3d R = k.R();
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col)
        EXPECT(near(c.rotation[3 * r + col], R(r, col), 1e-12),
               "camera " << i << ": rotation[" << 3 * r + col << "] = " << c.rotation[3 * r + col] << ", R(" << r
                         << ", " << col << ") = " << R(r, col));
    EXPECT(c.translation[0] == k.t.x() && c.translation[1] == k.t.y() && c.translation[2] == k.t.z(),
           "camera " << i << ": translation");
    EXPECT(set.image_path(i) == k.name, "camera " << i << ": image `" << set.image_path(i) << "`");
    EXPECT((pfh::camera_centre(c) - (-R.transpose() * k.t)).norm() < 1e-12, "camera " << i << ": centre");

    const std::vector<double> px = set.project(i, view);
    REQUIRE(px.size() == 2 * pts.size(), "camera " << i << ": " << px.size() << " values");
    for (size_t j = 0; j < pts.size(); ++j) {
      const Eigen::Vector2d want = pinhole(k, pts[j]);
      if (std::isnan(want.x())) {
        EXPECT(std::isnan(px[2 * j]) && std::isnan(px[2 * j + 1]), "camera " << i << " point " << j << ": behind");
      } else {
        EXPECT(near(px[2 * j], want.x(), 1e-9) && near(px[2 * j + 1], want.y(), 1e-9),
               "camera " << i << " point " << j << ": (" << px[2 * j] << ", " << px[2 * j + 1] << ") vs ("
                         << want.x() << ", " << want.y() << ")");
      }
    }
  }
  {
    const std::vector<double> px0 = set.project(0, view);
    EXPECT(std::isnan(px0[2 * g.size()]), "the point behind camera 0 gives NaN");
    EXPECT(px0[2 * (g.size() + 1)] > cams[0].width, "the outside point is right of the image");
  }

  // PCL's PointXYZ (16-byte float points) through pfh::view_of: the float coordinates projected.
  pcl::PointCloud<pcl::PointXYZ> cloud;
  for (const auto& p : pts) cloud.push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
  for (size_t i = 0; i < cams.size(); ++i) {
    const std::vector<double> px = set.project(i, pfh::view_of(cloud));
    size_t inside = 0;
    for (size_t j = 0; j < cloud.size(); ++j) {
      const Eigen::Vector2d want = pinhole(cams[i], cloud[j].getVector3fMap().cast<double>());
      if (std::isnan(want.x())) {
        EXPECT(std::isnan(px[2 * j]), "camera " << i << " point " << j << " (f32): behind");
        continue;
      }
      EXPECT(near(px[2 * j], want.x(), 1e-9) && near(px[2 * j + 1], want.y(), 1e-9),
             "camera " << i << " point " << j << " (f32)");
      if (want.x() >= 0 && want.x() < cams[i].width && want.y() >= 0 && want.y() < cams[i].height) ++inside;
    }
    // The host's report counts the same points inside.
    const std::vector<pfh::CameraReport> reports = pfh::report_cameras(set, &cloud);
    EXPECT(reports[i].points_inside && *reports[i].points_inside == inside,
           "camera " << i << ": report " << (reports[i].points_inside ? *reports[i].points_inside : 0) << ", formula "
                     << inside);
    if (i == 0) EXPECT(inside == g.size(), "camera 0 sees the grid but not the two extra points: " << inside);
  }

  // Moving the set with the world: the moved points project where the originals did.
  {
    pf::CameraSet moved = pf::CameraSet::load(model);
    const Eigen::Matrix3d Rs = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
    const pf_similarity s = pfh::make_similarity(2.5, Rs, Eigen::Vector3d(10, -4, 3));
    moved.transform(s);
    std::vector<double> moved_xyz;
    for (const auto& p : pts) {
      const Eigen::Vector3d q = 2.5 * (Rs * p) + Eigen::Vector3d(10, -4, 3);
      moved_xyz.insert(moved_xyz.end(), {q.x(), q.y(), q.z()});
    }
    const pf_points moved_view = pf::points_view(moved_xyz.data(), pts.size());
    for (size_t i = 0; i < cams.size(); ++i) {
      const std::vector<double> a = set.project(i, view), b = moved.project(i, moved_view);
      for (size_t j = 0; j < a.size(); ++j)
        EXPECT((std::isnan(a[j]) && std::isnan(b[j])) || near(a[j], b[j], 1e-9 * std::max(1.0, std::abs(a[j]))),
               "camera " << i << " value " << j << ": " << a[j] << " vs " << b[j]);
    }
    pf_similarity bad = s;
    bad.scale = -1;
    EXPECT(pf_camera_set_transform(moved.get(), &bad) == PF_STATUS_INVALID_ARGUMENT &&
               last().find("target_from_source") != std::string::npos,
           "bad similarity: `" << last() << "`");
  }

  // Error paths. A missing folder: PF_STATUS_IO naming it, and *out set to NULL.
  pf_camera_set* raw = reinterpret_cast<pf_camera_set*>(&cloud);  // any non-NULL value
  pf_status st = pf_camera_set_new_from_file("no_such_model", &raw);
  EXPECT(st == PF_STATUS_IO, "status " << st << " " << pf_status_str(st));
  EXPECT(raw == nullptr, "*out not NULL after a failure");
  EXPECT(last().find("no_such_model") != std::string::npos, "message `" << last() << "`");
  try {
    pf::CameraSet::load("no_such_model");
    EXPECT(false, "pf::CameraSet::load did not throw");
  } catch (const pf::Error& e) {
    EXPECT(e.status() == PF_STATUS_IO && e.message().find("no_such_model") != std::string::npos,
           "pf::Error " << e.what());
  }
  st = pf_camera_set_new_from_file(nullptr, &raw);
  EXPECT(st == PF_STATUS_NULL_ARGUMENT && raw == nullptr, "NULL path: status " << st);

  // A bad index: INVALID_ARGUMENT naming it and the count; out-param untouched.
  pf_camera c;
  std::memset(&c, 0xAB, sizeof c);
  pf_camera untouched;
  std::memset(&untouched, 0xAB, sizeof untouched);
  st = pf_camera_set_get_camera(set.get(), 3, &c);
  EXPECT(st == PF_STATUS_INVALID_ARGUMENT && last().find("3") != std::string::npos &&
             last().find("3 cameras") != std::string::npos,
         "status " << st << ", message `" << last() << "`");
  EXPECT(std::memcmp(&c, &untouched, sizeof c) == 0, "pf_camera written on failure");
  EXPECT(pf_camera_set_image_path(set.get(), 3) == nullptr, "image path out of range");

  // A short buffer: BUFFER_TOO_SMALL and the size needed; the size query with NULL.
  std::vector<double> buf(2 * pts.size() - 1, -1.0);
  size_t written = 0;
  st = pf_camera_set_project(set.get(), 0, &view, buf.data(), buf.size(), &written);
  EXPECT(st == PF_STATUS_BUFFER_TOO_SMALL && written == 2 * pts.size(), "status " << st << ", written " << written);
  written = 0;
  st = pf_camera_set_project(set.get(), 0, &view, nullptr, 0, &written);
  EXPECT(st == PF_STATUS_BUFFER_TOO_SMALL && written == 2 * pts.size(), "size query: status " << st);

  // A NaN coordinate: NON_FINITE_INPUT naming the point.
  std::vector<double> nan_xyz = xyz;
  nan_xyz[3 * 5 + 2] = std::numeric_limits<double>::quiet_NaN();
  const pf_points nan_view = pf::points_view(nan_xyz.data(), pts.size());
  try {
    set.project(0, nan_view);
    EXPECT(false, "NaN input did not throw");
  } catch (const pf::Error& e) {
    EXPECT(e.status() == PF_STATUS_NON_FINITE_INPUT && e.message().find("point 5") != std::string::npos,
           "pf::Error " << e.what());
  }

  // NULL handles.
  pf_camera_set_free(nullptr);
  EXPECT(pf_camera_set_len(nullptr) == 0, "len(NULL)");
  EXPECT(pf_camera_set_get_camera(nullptr, 0, &c) == PF_STATUS_NULL_ARGUMENT, "get_camera(NULL)");

  // The owner is move-only, and a moved-from owner holds nothing.
  pf::CameraSet other = std::move(set);
  EXPECT(other.size() == cams.size() && set.get() == nullptr && set.size() == 0, "move");

  return pft::finish("cameras_colmap");
}
