/* Registers a small cloud onto a moved copy of itself through the C API. */
#include <photofuse.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

int main(void) {
  enum { N = 300 };
  static double src[N][3], dst[N][3];
  pf_icp_params params;
  pf_similarity initial;
  pf_icp_result result;
  pf_points s, t;
  pf_status st;
  int i;
  for (i = 0; i < N; ++i) {
    double a = 0.37 * i, b = 0.11 * i;
    src[i][0] = cos(a) * (1.0 + 0.3 * sin(b));
    src[i][1] = 0.7 * sin(a);
    src[i][2] = 0.5 * cos(b);
    /* target_from_source: scale 2, translation (1, 0, 0), plus a little deterministic noise
       (an exact copy has zero residuals, which photofuse 0.1.0 rejects; see docs/c_api.md) */
    dst[i][0] = 2.0 * src[i][0] + 1.0 + 1e-3 * sin(12.9898 * i);
    dst[i][1] = 2.0 * src[i][1] + 1e-3 * sin(12.9898 * i + 78.233);
    dst[i][2] = 2.0 * src[i][2] + 1e-3 * sin(12.9898 * i + 156.466);
  }
  s.data = src; s.count = N; s.stride_bytes = sizeof src[0]; s.scalar_type = PF_SCALAR_TYPE_F64;
  t.data = dst; t.count = N; t.stride_bytes = sizeof dst[0]; t.scalar_type = PF_SCALAR_TYPE_F64;
  params = pf_icp_params_default();
  params.max_iterations = 30;
  memset(&initial, 0, sizeof initial);
  initial.scale = 1.9;
  initial.rotation[0] = initial.rotation[4] = initial.rotation[8] = 1.0;
  initial.translation[0] = 0.95;
  if (pf_abi_version() != PF_ABI_VERSION || strcmp(pf_version_string(), PF_EXPECT_VERSION) != 0) {
    fprintf(stderr, "consumer: library %s/ABI %u, expected %s/ABI %u\n", pf_version_string(), (unsigned)pf_abi_version(),
            PF_EXPECT_VERSION, (unsigned)PF_ABI_VERSION);
    return 1;
  }
  st = pf_register(&s, &t, &params, &initial, &result);
  if (st != PF_STATUS_OK) {
    fprintf(stderr, "consumer: pf_register: %s: %s\n", pf_status_str(st), pf_last_error_message());
    return 1;
  }
  printf("consumer: photofuse %s: scale %.6f translation %.6f %.6f %.6f after %u iterations\n", pf_version_string(),
         result.target_from_source.scale, result.target_from_source.translation[0],
         result.target_from_source.translation[1], result.target_from_source.translation[2], (unsigned)result.iterations);
  return fabs(result.target_from_source.scale - 2.0) < 1e-3 && fabs(result.target_from_source.translation[0] - 1.0) < 1e-3
             ? 0
             : 1;
}
