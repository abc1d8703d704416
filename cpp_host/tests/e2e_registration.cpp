// End to end: a seeded synthetic problem (synthetic.hpp) is written as binary PLY + GT JSON,
// read back the way `photofuse_host compare-icp` reads files, and registered by photofuse
// (C ABI) and by PCL with the same comparison code as the CLI.
//
// Case 1 (40 deg): photofuse within 0.5 deg / 0.5 % scale / 0.5 % of the diagonal, and its
//                  rotation error no worse than PCL's (plus 0.01 deg of slack at the
//                  noise floor, where both are right).
// Case 2 (120 deg): photofuse within the same bounds; PCL's result is printed beside it.
#include "compare.hpp"
#include "pcl_bridge.hpp"
#include "synthetic.hpp"
#include "test_util.hpp"

#include <iostream>
#include <string>

namespace {

constexpr double kMaxRotationDeg = 0.5;
constexpr double kMaxScalePct = 0.5;
constexpr double kMaxTranslationPct = 0.5;
constexpr double kNoiseFloorDeg = 0.01;

pfh::CompareResult run_case(double rotation_deg, const std::string& prefix) {
  pfh::SyntheticOptions o;
  o.rotation_deg = rotation_deg;
  const pfh::SyntheticCase c = pfh::make_synthetic(o);
  REQUIRE(c.target->size() == 20000 && c.source->size() == 5000, "sizes " << c.target->size() << ", " << c.source->size());
  pfh::write_synthetic(c, ".", prefix);

  // Read back exactly as the CLI does.
  const pfh::Cloud::ConstPtr target = pfh::load_ply(prefix + "target.ply");
  const pfh::Cloud::ConstPtr source = pfh::load_ply(prefix + "source.ply");
  REQUIRE(target->size() == c.target->size() && source->size() == c.source->size(), "PLY round trip sizes");
  EXPECT(source->points[123].x == c.source->points[123].x && target->points[4567].z == c.target->points[4567].z,
         "binary PLY round trip is exact");
  pfh::CompareOptions options;
  options.ground_truth = pfh::read_similarity_json(prefix + "gt.json");
  EXPECT(options.ground_truth->scale == c.target_from_source.scale, "GT JSON round trip");

  std::cout << "=== case: source rotated " << rotation_deg << " deg, scale " << o.source_scale << ", offset ("
            << o.translation.transpose() << ") ===\n";
  const pfh::CompareResult r = pfh::compare_icp(source, target, options);
  pfh::print_comparison(std::cout, r);
  std::cout << std::endl;
  return r;
}

void expect_photofuse_accurate(const pfh::CompareResult& r, const char* which) {
  REQUIRE(r.photofuse.ok, which << ": photofuse failed: " << r.photofuse.error);
  REQUIRE(r.photofuse.gt.has_value(), which << ": no GT errors");
  const pfh::GtError& e = *r.photofuse.gt;
  EXPECT(e.rotation_deg < kMaxRotationDeg, which << ": rotation error " << e.rotation_deg << " deg");
  EXPECT(e.scale_pct < kMaxScalePct, which << ": scale error " << e.scale_pct << " %");
  EXPECT(e.translation_pct < kMaxTranslationPct, which << ": translation error " << e.translation_pct << " %");
  EXPECT(r.photofuse.accuracy.inlier_fraction > 0.8, which << ": inliers " << r.photofuse.accuracy.inlier_fraction);
}

}  // namespace

int main() {
  const pfh::CompareResult a = run_case(40.0, "e2e_40_");
  expect_photofuse_accurate(a, "40 deg");
  if (a.pcl.ok && a.photofuse.gt && a.pcl.gt) {
    EXPECT(a.photofuse.gt->rotation_deg <= a.pcl.gt->rotation_deg + kNoiseFloorDeg,
           "40 deg: photofuse rotation error " << a.photofuse.gt->rotation_deg << " deg is worse than PCL's "
                                               << a.pcl.gt->rotation_deg << " deg");
  }

  const pfh::CompareResult b = run_case(120.0, "e2e_120_");
  expect_photofuse_accurate(b, "120 deg");
  if (b.pcl.ok && b.pcl.gt)
    std::cout << "120 deg: PCL rotation error " << b.pcl.gt->rotation_deg << " deg (not asserted)\n";
  else
    std::cout << "120 deg: PCL failed: " << b.pcl.error << " (not asserted)\n";

  return pft::finish("e2e_registration");
}
