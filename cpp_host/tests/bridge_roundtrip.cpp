// pcl_bridge: the zero-copy point view and the row-major <-> Eigen conversions;
// cv_bridge: the BGR view of a cv::Mat, its step, and its round trip.
#include "cv_bridge.hpp"
#include "pcl_bridge.hpp"
#include "photofuse.hpp"
#include "test_util.hpp"

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <vector>

namespace {

void pcl_view() {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  for (int i = 0; i < 5; ++i) cloud.push_back(pcl::PointXYZ(1.0f * i, 10.0f + i, 100.0f + i));
  const pf_points v = pfh::view_of(cloud);
  EXPECT(v.count == 5 && v.scalar_type == PF_SCALAR_TYPE_F32, "count " << v.count);
  EXPECT(v.stride_bytes == sizeof(pcl::PointXYZ) && v.stride_bytes == 16, "stride " << v.stride_bytes);
  EXPECT(v.data == static_cast<const void*>(&cloud.points[0].x), "the view must alias the cloud (no copy)");
  for (size_t i = 0; i < v.count; ++i) {
    const float* p = reinterpret_cast<const float*>(static_cast<const char*>(v.data) + i * v.stride_bytes);
    EXPECT(p[0] == cloud[i].x && p[1] == cloud[i].y && p[2] == cloud[i].z, "point " << i);
  }
  const pcl::PointCloud<pcl::PointXYZ> empty;
  const pf_points e = pfh::view_of(empty);
  EXPECT(e.count == 0 && e.data == nullptr, "empty view");

  // Another layout: PointXYZRGBNormal (48 bytes) passes with its own stride.
  pcl::PointCloud<pcl::PointXYZRGBNormal> rich;
  pcl::PointXYZRGBNormal q;
  q.x = 1;
  q.y = 2;
  q.z = 3;
  rich.push_back(q);
  q.x = 4;
  rich.push_back(q);
  const pf_points w = pfh::view_of(rich);
  EXPECT(w.stride_bytes == sizeof(pcl::PointXYZRGBNormal), "stride " << w.stride_bytes);
  EXPECT(*reinterpret_cast<const float*>(static_cast<const char*>(w.data) + w.stride_bytes) == 4.0f, "second x");

  // The library reads the strided view: the same problem passed as PCL's 16-byte points,
  // as packed float triples and as packed doubles gives bit-identical results.
  pcl::PointCloud<pcl::PointXYZ> src, dst;
  for (int i = 0; i < 600; ++i) {
    const double a = 0.37 * i, b = 0.11 * i;
    const Eigen::Vector3d p(std::cos(a) * (1 + 0.3 * std::sin(b)), 0.7 * std::sin(a), 0.5 * std::cos(b));
    const Eigen::Vector3d q = 1.5 * p + Eigen::Vector3d(0.25, -0.5, 0.1) +
                              1e-3 * Eigen::Vector3d(std::sin(12.9898 * i), std::sin(78.233 * i), std::sin(37.719 * i));
    src.push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
    dst.push_back(pcl::PointXYZ(float(q.x()), float(q.y()), float(q.z())));
  }
  std::vector<float> src_f, dst_f;
  std::vector<double> src_d, dst_d;
  for (size_t i = 0; i < src.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      src_f.push_back(src[i].data[k]);
      dst_f.push_back(dst[i].data[k]);
      src_d.push_back(src[i].data[k]);
      dst_d.push_back(dst[i].data[k]);
    }
  pf_icp_params p = pf_icp_params_default();
  p.coarse_alignment = false;
  p.max_iterations = 40;
  const pf_similarity init = pfh::make_similarity(1.4, Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.2, -0.45, 0.1));
  const pf_icp_result r1 = pf::register_points(pfh::view_of(src), pfh::view_of(dst), &p, &init);
  const pf_icp_result r2 = pf::register_points(pf::points_view(src_f.data(), src.size()),
                                               pf::points_view(dst_f.data(), dst.size()), &p, &init);
  const pf_icp_result r3 = pf::register_points(pf::points_view(src_d.data(), src.size()),
                                               pf::points_view(dst_d.data(), dst.size()), &p, &init);
  EXPECT(std::abs(r1.target_from_source.scale - 1.5) < 1e-2, "scale " << r1.target_from_source.scale);
  EXPECT(std::memcmp(&r1.target_from_source, &r2.target_from_source, sizeof(pf_similarity)) == 0 &&
             std::memcmp(&r1.target_from_source, &r3.target_from_source, sizeof(pf_similarity)) == 0,
         "stride-16 F32, packed F32 and packed F64 views disagree: scales " << r1.target_from_source.scale << ", "
                                                                            << r2.target_from_source.scale << ", "
                                                                            << r3.target_from_source.scale);
  // pf_icp_result::matrix is the row-major 4x4 of target_from_source.
  const Eigen::Matrix4d m = pfh::to_matrix4d(r1.target_from_source);
  double worst = 0;
  for (int i = 0; i < 16; ++i) worst = std::max(worst, std::abs(r1.matrix[i] - m(i / 4, i % 4)));
  EXPECT(worst < 1e-12, "pf_icp_result::matrix vs to_matrix4d(target_from_source): " << worst);
}

void matrices() {
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  const pf_similarity s = pfh::make_similarity(0.37, r, Eigen::Vector3d(10, -20, 30));
  // Row-major storage: rotation[3*row + col].
  EXPECT(s.rotation[1] == r(0, 1) && s.rotation[3] == r(1, 0) && s.rotation[5] == r(1, 2), "row-major layout");

  const Eigen::Matrix4d m = pfh::to_matrix4d(s);
  EXPECT((m.topLeftCorner<3, 3>() - 0.37 * r).cwiseAbs().maxCoeff() < 1e-15, "top-left block is scale * R");
  EXPECT(m(0, 3) == 10 && m(1, 3) == -20 && m(2, 3) == 30 && m(3, 3) == 1 && m(3, 0) == 0, "translation column");

  // Matrix and similarity agree on a point.
  const Eigen::Vector3d x(0.3, -1.2, 2.5);
  const Eigen::Vector4d hx = m * x.homogeneous();
  EXPECT((hx.head<3>() - pfh::apply(s, x)).norm() < 1e-12, "matrix vs apply");

  // The same layout as pf_icp_result::matrix (row-major 4x4).
  double row_major[16];
  Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> row_major_map(row_major);
  row_major_map = m;
  EXPECT(row_major[3] == 10 && row_major[7] == -20 && row_major[11] == 30, "row-major 4x4 translation slots");

  // Round trips: double and float.
  const pf_similarity back = pfh::similarity_from_matrix(m);
  double worst = std::abs(back.scale - s.scale);
  for (int i = 0; i < 9; ++i) worst = std::max(worst, std::abs(back.rotation[i] - s.rotation[i]));
  for (int i = 0; i < 3; ++i) worst = std::max(worst, std::abs(back.translation[i] - s.translation[i]));
  EXPECT(worst < 1e-12, "double round trip error " << worst);
  const pf_similarity backf = pfh::similarity_from_matrix(pfh::to_matrix4f(s));
  EXPECT(std::abs(backf.scale - s.scale) < 1e-6 && std::abs(backf.translation[2] - 30) < 1e-4,
         "float round trip scale " << backf.scale);
  const Eigen::Matrix3d rf = pfh::rotation_of(backf);
  EXPECT((rf * rf.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12,
         "float round trip re-orthonormalised");

  // Inverse.
  const pf_similarity inv = pfh::inverse(s);
  EXPECT((pfh::apply(inv, pfh::apply(s, x)) - x).norm() < 1e-12, "inverse");
}

void cv_view() {
  // A 7x5 BGR image with a known pattern, then a non-continuous ROI (step > 3 * width).
  cv::Mat img(5, 7, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar(x), uchar(10 * y), uchar(200));
  const pfh::ImageViewBgr8 v = pfh::view_of(img);
  EXPECT(v.width == 7 && v.height == 5 && v.step_bytes == 21 && v.data == img.data, "full view");
  EXPECT(pfh::pixel(v, 3, 2)[0] == 3 && pfh::pixel(v, 3, 2)[1] == 20 && pfh::pixel(v, 3, 2)[2] == 200, "B, G, R");

  const cv::Mat roi = img(cv::Rect(2, 1, 4, 3));
  const pfh::ImageViewBgr8 rv = pfh::view_of(roi);
  EXPECT(rv.width == 4 && rv.height == 3 && rv.step_bytes == 21 && !roi.isContinuous(), "ROI keeps the parent step");
  EXPECT(pfh::pixel(rv, 0, 0)[0] == 2 && pfh::pixel(rv, 0, 0)[1] == 10, "ROI origin");
  EXPECT(pfh::pixel(rv, 3, 2)[0] == 5 && pfh::pixel(rv, 3, 2)[1] == 30, "ROI corner");
  const cv::Mat back = pfh::mat_of(rv);
  EXPECT(back.data == roi.data && back.step[0] == roi.step[0] && cv::norm(back, roi, cv::NORM_INF) == 0,
         "mat_of(view_of(roi)) is the ROI, without a copy");

  // Other types are refused.
  cv::Mat gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  bool threw = false;
  try {
    (void)pfh::view_of(gray);
  } catch (const std::invalid_argument&) {
    threw = true;
  }
  EXPECT(threw, "a CV_8UC1 image must be refused");

  // Through a PNG file and back (imgcodecs): BGR order survives.
  const std::string path = "bridge_roundtrip.png";
  EXPECT(cv::imwrite(path, img), "imwrite " << path);
  const cv::Mat read = cv::imread(path, cv::IMREAD_COLOR);
  const pfh::ImageViewBgr8 r = pfh::view_of(read);
  EXPECT(r.width == 7 && r.height == 5 && std::memcmp(pfh::pixel(r, 6, 4), pfh::pixel(v, 6, 4), 3) == 0,
         "PNG round trip");
}

}  // namespace

int main() {
  pcl_view();
  matrices();
  cv_view();
  return pft::finish("bridge_roundtrip");
}
