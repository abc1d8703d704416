// Two translation units include the C header (twice here) and the C++ wrapper: everything
// they declare is extern "C" declarations or inline, so one executable links without
// duplicate symbols.
#include <photofuse.h>
#include <photofuse.h>
#include "photofuse.hpp"
#include "photofuse.hpp"

#include <string>

std::string version_from_a() { return pf::version() + "/" + std::to_string(pf_abi_version()); }

bool check_from_a() {
  try {
    pf::check(pf_register(nullptr, nullptr, nullptr, nullptr, nullptr));
  } catch (const pf::Error& e) {
    return e.status() == PF_STATUS_NULL_ARGUMENT;
  }
  return false;
}
