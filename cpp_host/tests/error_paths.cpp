// pf_register's failure contract: the status code, a message in pf_last_error_message()
// for this thread only, and out-params untouched on failure.
#include "photofuse.hpp"
#include "test_util.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace {

std::vector<float> random_cloud(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> xyz(3 * n);
  for (auto& v : xyz) v = u(rng);
  return xyz;
}

bool untouched(const pf_icp_result& r) {
  pf_icp_result sentinel;
  std::memset(&sentinel, 0xAB, sizeof sentinel);
  return std::memcmp(&r, &sentinel, sizeof r) == 0;
}

std::string last() { return pf_last_error_message(); }

}  // namespace

int main() {
  const std::vector<float> a = random_cloud(400, 1);
  const pf_points target = pf::points_view(a.data(), 400);
  pf_icp_result out;

  // NULL source.
  std::memset(&out, 0xAB, sizeof out);
  pf_status st = pf_register(nullptr, &target, nullptr, nullptr, &out);
  EXPECT(st == PF_STATUS_NULL_ARGUMENT, "status " << st << " " << pf_status_str(st));
  EXPECT(!last().empty() && last().find("source") != std::string::npos, "message `" << last() << "`");
  EXPECT(untouched(out), "out_result written on failure");

  // NULL out_result.
  st = pf_register(&target, &target, nullptr, nullptr, nullptr);
  EXPECT(st == PF_STATUS_NULL_ARGUMENT && last().find("out_result") != std::string::npos,
         "status " << st << ", message `" << last() << "`");

  // A NaN at index 7 of the source: NON_FINITE_INPUT, and the message names the point.
  std::vector<float> b = a;
  b[3 * 7 + 1] = std::numeric_limits<float>::quiet_NaN();
  const pf_points nan_source = pf::points_view(b.data(), 400);
  std::memset(&out, 0xAB, sizeof out);
  st = pf_register(&nan_source, &target, nullptr, nullptr, &out);
  EXPECT(st == PF_STATUS_NON_FINITE_INPUT, "status " << st << " " << pf_status_str(st));
  EXPECT(last().find("point 7") != std::string::npos && last().find("source") != std::string::npos,
         "message `" << last() << "`");
  EXPECT(untouched(out), "out_result written on failure");

  // An infinite coordinate in the target (F64 view).
  std::vector<double> d(a.begin(), a.end());
  d[3 * 12] = std::numeric_limits<double>::infinity();
  const pf_points inf_target = pf::points_view(d.data(), 400);
  st = pf_register(&target, &inf_target, nullptr, nullptr, &out);
  EXPECT(st == PF_STATUS_NON_FINITE_INPUT && last().find("point 12") != std::string::npos,
         "status " << st << ", message `" << last() << "`");

  // An invalid scalar_type: INVALID_ENUM, message names the field and the value.
  pf_points bad = target;
  bad.scalar_type = 7;
  st = pf_register(&bad, &target, nullptr, nullptr, &out);
  EXPECT(st == PF_STATUS_INVALID_ENUM, "status " << st << " " << pf_status_str(st));
  EXPECT(last().find("scalar_type") != std::string::npos && last().find('7') != std::string::npos,
         "message `" << last() << "`");

  // A stride shorter than three scalars: INVALID_ARGUMENT.
  pf_points short_stride = target;
  short_stride.stride_bytes = 8;
  st = pf_register(&short_stride, &target, nullptr, nullptr, &out);
  EXPECT(st == PF_STATUS_INVALID_ARGUMENT && last().find("stride") != std::string::npos,
         "status " << st << ", message `" << last() << "`");

  // Invalid parameters: INVALID_ARGUMENT naming the field.
  pf_icp_params p = pf_icp_params_default();
  p.max_iterations = 0;
  st = pf_register(&target, &target, &p, nullptr, &out);
  EXPECT(st == PF_STATUS_INVALID_ARGUMENT && last().find("max_iterations") != std::string::npos,
         "status " << st << ", message `" << last() << "`");

  // The C++ wrapper carries status and message.
  try {
    pf::register_points(bad, target);
    EXPECT(false, "pf::register_points did not throw");
  } catch (const pf::Error& e) {
    EXPECT(e.status() == PF_STATUS_INVALID_ENUM && e.message().find("scalar_type") != std::string::npos &&
               std::string(e.what()).find("invalid enum value") != std::string::npos,
           "pf::Error status " << e.status() << " what `" << e.what() << "`");
  }

  // The message is per thread: a fresh thread sees none, and its own failure leaves ours.
  st = pf_register(nullptr, &target, nullptr, nullptr, &out);
  const std::string mine = last();
  std::string theirs_before = "unset", theirs_after;
  std::thread t([&] {
    theirs_before = pf_last_error_message();
    pf_points x = target;
    x.scalar_type = 99;
    pf_icp_result o;
    (void)pf_register(&x, &target, nullptr, nullptr, &o);
    theirs_after = pf_last_error_message();
  });
  t.join();
  EXPECT(theirs_before.empty(), "new thread sees `" << theirs_before << "`");
  EXPECT(theirs_after.find("99") != std::string::npos, "other thread's message `" << theirs_after << "`");
  EXPECT(last() == mine, "this thread's message changed to `" << last() << "`");

  // A success clears the message and writes the result; `initial` skips the coarse search.
  // (The target is a moved, slightly noisy copy: an exact copy leaves zero residuals.)
  std::vector<float> moved(a.size());
  for (size_t i = 0; i < a.size(); ++i)
    moved[i] = 1.5f * a[i] + (i % 3 == 1 ? 0.25f : 0.0f) + 1e-3f * static_cast<float>(std::sin(12.9898 * i));
  const pf_points moved_view = pf::points_view(moved.data(), 400);
  pf_similarity initial{};
  initial.scale = 1.4;
  initial.rotation[0] = initial.rotation[4] = initial.rotation[8] = 1.0;
  pf_icp_params quick = pf_icp_params_default();
  quick.max_iterations = 30;
  std::memset(&out, 0xAB, sizeof out);
  st = pf_register(&target, &moved_view, &quick, &initial, &out);
  EXPECT(st == PF_STATUS_OK, "status " << st << " message `" << last() << "`");
  EXPECT(last().empty(), "message after success `" << last() << "`");
  EXPECT(!untouched(out) && std::abs(out.target_from_source.scale - 1.5) < 1e-2 && out.iterations >= 1,
         "scale " << out.target_from_source.scale << ", iterations " << out.iterations);

  // A non-orthonormal `initial` is rejected.
  initial.rotation[0] = 2.0;
  st = pf_register(&target, &moved_view, &quick, &initial, &out);
  EXPECT(st == PF_STATUS_INVALID_ARGUMENT && last().find("initial") != std::string::npos,
         "status " << st << ", message `" << last() << "`");

  return pft::finish("error_paths");
}
