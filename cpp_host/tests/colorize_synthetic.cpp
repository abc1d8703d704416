// Colour projection through the C ABI and the host's colorize code: a plane z = 0 over
// [-1, 1]^2 seen from (0, 0, 3) looking down by one PINHOLE camera (a COLMAP text model written
// here by hand), its photo drawn with OpenCV: left half red, right half blue. A small plane at
// z = 1 over [0.3, 0.7] x [-0.2, 0.2] sits between the big plane and the camera and hides
// [0.45, 1.05] x [-0.3, 0.3] of it. Asserts: red on the left, blue on the right (n_photos 1),
// the occluder blue and seen, the hidden part unseen (n_photos 0), the same colours in the PLY
// the host writes, and pf_view_of passing a padded ROI without a copy. Leaves
// colorize_mesh.ply, colorize_model/ and colorize_images/ for the `photofuse_host colorize` test.
#include "colorize.hpp"
#include "cv_bridge.hpp"
#include "photofuse.hpp"
#include "test_util.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <pcl/conversions.h>
#include <pcl/io/ply_io.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace {

constexpr int kW = 200, kH = 150;
constexpr double kF = 150.0;

// A grid of n x n vertices over [x0, x1] x [y0, y1] at height z, wound counter-clockwise from +z.
void add_grid(pcl::PolygonMesh& mesh, pcl::PointCloud<pcl::PointXYZ>& cloud, int n, float x0, float x1, float y0,
              float y1, float z) {
  const uint32_t base = static_cast<uint32_t>(cloud.size());
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      cloud.push_back(pcl::PointXYZ(x0 + (x1 - x0) * i / (n - 1), y0 + (y1 - y0) * j / (n - 1), z));
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const pcl::index_t v = static_cast<pcl::index_t>(base) + j * n + i;
      pcl::Vertices a, b;
      a.vertices = {v, v + 1, v + n + 1};
      b.vertices = {v, v + n + 1, v + n};
      mesh.polygons.push_back(a);
      mesh.polygons.push_back(b);
    }
}

struct Expect {
  int seen_red = 0, seen_blue = 0, hidden = 0, occluder = 0;
};

// Checks colours (0..1) and n_photos of every vertex in a region with a known answer.
Expect check(const pcl::PointCloud<pcl::PointXYZ>& v, const std::vector<float>& rgb, const std::vector<uint16_t>& n,
             float tolerance) {
  Expect e;
  auto near = [&](size_t i, float r, float g, float b) {
    return std::fabs(rgb[3 * i] - r) <= tolerance && std::fabs(rgb[3 * i + 1] - g) <= tolerance &&
           std::fabs(rgb[3 * i + 2] - b) <= tolerance;
  };
  for (size_t i = 0; i < v.size(); ++i) {
    const float x = v[i].x, y = v[i].y, z = v[i].z;
    if (z > 0.5f) {  // the occluder
      if (x >= 0.4f && x <= 0.6f && std::fabs(y) <= 0.1f) {
        EXPECT(n[i] == 1 && near(i, 0, 0, 1), "occluder vertex " << i << " (" << x << ", " << y << ") n=" << n[i]);
        ++e.occluder;
      }
      continue;
    }
    if (x <= -0.15f && x >= -0.8f && std::fabs(y) <= 0.8f) {
      EXPECT(n[i] == 1 && near(i, 1, 0, 0), "left vertex " << i << " (" << x << ", " << y << ") n=" << n[i]
                                                           << " rgb=" << rgb[3 * i] << "," << rgb[3 * i + 1] << ","
                                                           << rgb[3 * i + 2]);
      ++e.seen_red;
    } else if ((x >= 0.15f && x <= 0.3f && std::fabs(y) <= 0.8f) ||
               (x >= 0.5f && x <= 0.8f && std::fabs(y) >= 0.45f && std::fabs(y) <= 0.8f)) {
      EXPECT(n[i] == 1 && near(i, 0, 0, 1), "right vertex " << i << " (" << x << ", " << y << ") n=" << n[i]);
      ++e.seen_blue;
    } else if (x >= 0.55f && x <= 0.95f && std::fabs(y) <= 0.2f) {
      EXPECT(n[i] == 0, "hidden vertex " << i << " (" << x << ", " << y << ") n=" << n[i]);
      EXPECT(rgb[3 * i] == 0 && rgb[3 * i + 1] == 0 && rgb[3 * i + 2] == 0, "hidden vertex " << i << " is not black");
      ++e.hidden;
    }
  }
  return e;
}

}  // namespace

int main() {
  pf::require_abi();
  namespace fs = std::filesystem;

  // The camera: centre (0, 0, 3), looking down -z; camera_from_world R = diag(1, -1, -1)
  // (quaternion w=0, x=1), t = -R C = (0, 0, 3). World (x, y, 0) projects to
  // (f x / 3 + W/2, -f y / 3 + H/2): world x < 0 is the image's left half.
  fs::create_directories("colorize_model");
  {
    std::ofstream c("colorize_model/cameras.txt"), im("colorize_model/images.txt"), p("colorize_model/points3D.txt");
    c << "1 PINHOLE " << kW << " " << kH << " " << kF << " " << kF << " " << kW / 2 << " " << kH / 2 << "\n";
    im << "1 0 1 0 0 0 0 3 1 photo.png\n\n";
  }
  fs::create_directories("colorize_images");
  cv::Mat photo(kH, kW, CV_8UC3, cv::Scalar(255, 0, 0));                        // blue (BGR)
  cv::rectangle(photo, cv::Rect(0, 0, kW / 2, kH), cv::Scalar(0, 0, 255), cv::FILLED);  // red left half
  REQUIRE(cv::imwrite("colorize_images/photo.png", photo), "cannot write colorize_images/photo.png");

  pcl::PolygonMesh mesh;
  pcl::PointCloud<pcl::PointXYZ> cloud;
  add_grid(mesh, cloud, 41, -1, 1, -1, 1, 0);
  add_grid(mesh, cloud, 9, 0.3f, 0.7f, -0.2f, 0.2f, 1);
  pcl::toPCLPointCloud2(cloud, mesh.cloud);
  REQUIRE(pcl::io::savePLYFileBinary("colorize_mesh.ply", mesh) == 0, "cannot write colorize_mesh.ply");

  // Through the host code, as `photofuse_host colorize` runs it.
  const pfh::ColorizeMesh m = pfh::load_colorize_mesh("colorize_mesh.ply");
  REQUIRE(m.vertices->size() == cloud.size(), m.vertices->size() << " vertices");
  REQUIRE(m.triangles.size() == 3 * mesh.polygons.size(), m.triangles.size() / 3 << " triangles");
  const pf::CameraSet cameras = pf::CameraSet::load("colorize_model");
  REQUIRE(cameras.size() == 1, cameras.size() << " cameras");
  const std::vector<cv::Mat> images = pfh::load_photos(cameras, "colorize_images");
  const pf::PhotoSet photos = pfh::make_photo_set(cameras, images);
  EXPECT(photos.size() == 1, photos.size());
  const pfh::ColorizeResult r = pfh::colorize(m, photos);
  REQUIRE(r.field.rgb.size() == 3 * cloud.size(), r.field.rgb.size());
  const Expect e = check(*m.vertices, r.field.rgb, r.field.n_photos, 1e-4f);
  EXPECT(e.seen_red > 100 && e.seen_blue > 50 && e.hidden > 20 && e.occluder > 5,
         "regions: red " << e.seen_red << " blue " << e.seen_blue << " hidden " << e.hidden << " occluder "
                         << e.occluder);

  // The PLY the host writes: the same colours in 8 bits.
  pfh::write_coloured_ply("colorize_out.ply", m, r);
  pcl::PolygonMesh back;
  REQUIRE(pcl::io::loadPLYFile("colorize_out.ply", back) >= 0, "cannot read colorize_out.ply");
  pcl::PointCloud<pcl::PointXYZRGB> coloured;
  pcl::fromPCLPointCloud2(back.cloud, coloured);
  REQUIRE(coloured.size() == cloud.size() && back.polygons.size() == mesh.polygons.size(),
          coloured.size() << " vertices, " << back.polygons.size() << " faces");
  std::vector<float> rgb8(3 * coloured.size());
  for (size_t i = 0; i < coloured.size(); ++i) {
    rgb8[3 * i] = coloured[i].r / 255.0f;
    rgb8[3 * i + 1] = coloured[i].g / 255.0f;
    rgb8[3 * i + 2] = coloured[i].b / 255.0f;
  }
  check(*m.vertices, rgb8, r.field.n_photos, 1e-6f);

  // A padded ROI of a bigger Mat passes as a view (step > 3 * cols) and gives the same field.
  cv::Mat big(kH + 10, kW + 30, CV_8UC3, cv::Scalar(0, 255, 0));
  photo.copyTo(big(cv::Rect(7, 4, kW, kH)));
  const cv::Mat roi = big(cv::Rect(7, 4, kW, kH));
  const pf_image_view v = pfh::pf_view_of(roi);
  EXPECT(v.row_stride_bytes == 3u * (kW + 30) && v.data == roi.data, "the view is not the ROI itself");
  pf::PhotoSet roi_photos;
  roi_photos.add_image(cameras, 0, v);
  const pfh::ColorizeResult r2 = pfh::colorize(m, roi_photos);
  EXPECT(r2.field.rgb == r.field.rgb && r2.field.n_photos == r.field.n_photos, "ROI view differs from the photo");

  // Errors: a photo of another size names both sizes.
  try {
    pf::PhotoSet bad;
    bad.add_image(cameras, 0, pfh::pf_view_of(photo(cv::Rect(0, 0, kW - 1, kH))));
    EXPECT(false, "a 199x150 photo for a 200x150 camera was accepted");
  } catch (const pf::Error& err) {
    EXPECT(err.status() == PF_STATUS_INVALID_ARGUMENT, err.what());
    EXPECT(err.message().find("199x150") != std::string::npos && err.message().find("200x150") != std::string::npos,
           err.message());
  }
  return pft::finish("colorize_synthetic");
}
