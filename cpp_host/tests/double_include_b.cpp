#include "photofuse.hpp"
#include <photofuse.h>

#include <cstdio>
#include <string>

std::string version_from_a();
bool check_from_a();

int main() {
  const std::string b = pf::version() + "/" + std::to_string(pf_abi_version());
  const std::string a = version_from_a();
  if (a != b || !check_from_a()) {
    std::fprintf(stderr, "double include: a=%s b=%s\n", a.c_str(), b.c_str());
    return 1;
  }
  std::printf("two TUs agree: %s\n", a.c_str());
  return 0;
}
