/* The header compiles as strict C11 (-std=c11 -Wall -Wextra -Wpedantic -Werror) and links. */
#include <photofuse.h>
#include <photofuse.h> /* the include guard holds */

#include <stddef.h>
#include <stdio.h>
#include <string.h>

_Static_assert(sizeof(pf_status) == 4, "pf_status is a uint32_t in C");
_Static_assert(PF_STATUS_OK == 0, "PF_STATUS_OK is 0");
_Static_assert(PF_ABI_VERSION >= 1, "PF_ABI_VERSION is a positive integer constant");
_Static_assert(sizeof(pf_distortion_model) == 4, "pf_distortion_model is a uint32_t in C");
_Static_assert(PF_DISTORTION_MODEL_NONE == 0 && PF_DISTORTION_MODEL_OPENCV == 4, "distortion model values");
_Static_assert(offsetof(pf_camera, distortion_model) == 40 && offsetof(pf_camera, distortion) == 48 &&
                   offsetof(pf_camera, rotation) == 80 && offsetof(pf_camera, translation) == 152 &&
                   sizeof(pf_camera) == 176,
               "pf_camera layout");

int main(void) {
  const char *v = pf_version_string();
  uint32_t abi = pf_abi_version();
  pf_icp_params params = pf_icp_params_default();
  pf_points none = {NULL, 0, 3 * sizeof(float), PF_SCALAR_TYPE_F32};
  pf_icp_result result;
  pf_status st = pf_register(NULL, &none, &params, NULL, &result);
  /* The camera set: an opaque handle; failures set *out to NULL; NULL is fine where stated. */
  pf_camera_set *set = (pf_camera_set *)&result;
  pf_status cst = pf_camera_set_new_from_file(NULL, &set);
  pf_camera_set_free(NULL);
  if (cst != PF_STATUS_NULL_ARGUMENT || set != NULL || pf_camera_set_len(NULL) != 0 ||
      pf_camera_set_image_path(NULL, 0) != NULL) {
    fprintf(stderr, "pf_camera_set_new_from_file(NULL, ...) = %u (%s)\n", (unsigned)cst, pf_status_str(cst));
    return 1;
  }
  if (v == NULL || strcmp(v, PF_VERSION_STRING) != 0) {
    fprintf(stderr, "pf_version_string() = %s, header PF_VERSION_STRING = %s\n", v ? v : "(null)", PF_VERSION_STRING);
    return 1;
  }
  if (abi != PF_ABI_VERSION) {
    fprintf(stderr, "pf_abi_version() = %u, header PF_ABI_VERSION = %u\n", (unsigned)abi, (unsigned)PF_ABI_VERSION);
    return 1;
  }
  if (st != PF_STATUS_NULL_ARGUMENT || pf_last_error_message()[0] == '\0') {
    fprintf(stderr, "pf_register(NULL, ...) = %u (%s)\n", (unsigned)st, pf_status_str(st));
    return 1;
  }
  printf("C11: photofuse %s, ABI %u; NULL source -> %s: %s\n", v, (unsigned)abi, pf_status_str(st),
         pf_last_error_message());
  return 0;
}
