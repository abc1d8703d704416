# Stages photofuse's C library as a relocatable prefix that CMake (find_package) and
# pkg-config consumers can use, from what `cargo build` left in the target directory.
#
#   cargo build --release
#   cmake -DPREFIX=<dir> -DCARGO_TARGET_DIR=<repo>/target -DPROFILE=release \
#         -DSOURCE_DIR=<repo> -P cmake/install.cmake
#
# Writes (N = PF_ABI_VERSION from include/photofuse.h):
#   <PREFIX>/include/photofuse.h
#   <PREFIX>/lib/libphotofuse.so.N                      the cdylib
#   <PREFIX>/lib/libphotofuse.so                        development link (see below)
#   <PREFIX>/lib/libphotofuse.a                         the staticlib
#   <PREFIX>/lib/cmake/photofuse/photofuseConfig.cmake  imported targets photofuse::photofuse
#   <PREFIX>/lib/cmake/photofuse/photofuseConfigVersion.cmake       and ::photofuse_static
#   <PREFIX>/lib/pkgconfig/photofuse.pc
# Nothing is written outside PREFIX: no export(PACKAGE), no user package registry.
#
# SONAME. cargo links the cdylib without DT_SONAME. A consumer linked against a library
# without one records in DT_NEEDED whatever name the linker was given. In order:
#   1. the file already has DT_SONAME libphotofuse.so.N (e.g. a build.rs line
#      `cargo:rustc-cdylib-link-arg=-Wl,-soname,libphotofuse.so.N`): used as is;
#   2. patchelf is found (and PF_PATCHELF is not OFF): the staged copy gets the SONAME;
#   3. otherwise the staged copy keeps none; the config sets IMPORTED_NO_SONAME so CMake
#      links with -L<libdir> -lphotofuse, and lib/libphotofuse.so is a one-line GNU ld
#      script `INPUT(-l:libphotofuse.so.N)` (as glibc's libc.so is), so that consumers still
#      record DT_NEEDED libphotofuse.so.N. -DPF_DEV_LINK=symlink makes it a plain symlink
#      instead; consumers then record DT_NEEDED libphotofuse.so.
# In cases 1 and 2, lib/libphotofuse.so is a symlink to libphotofuse.so.N.
#
# Optional: -DPF_PATCHELF=OFF|<path>, -DPF_DEV_LINK=script|symlink,
#           -DPF_NATIVE_STATIC_LIBS="<what cargo prints>" (see PF_NATIVE_STATIC_LIBS below).
cmake_minimum_required(VERSION 3.25)

foreach(var PREFIX CARGO_TARGET_DIR SOURCE_DIR)
  if(NOT DEFINED ${var} OR "${${var}}" STREQUAL "")
    message(FATAL_ERROR "install.cmake: -D${var}=... is required "
      "(usage: cmake -DPREFIX=<dir> -DCARGO_TARGET_DIR=<target> -DPROFILE=release -DSOURCE_DIR=<repo> -P cmake/install.cmake)")
  endif()
endforeach()
if(NOT DEFINED PROFILE OR PROFILE STREQUAL "")
  set(PROFILE release)
endif()
if(NOT DEFINED PF_DEV_LINK)
  set(PF_DEV_LINK script)
endif()
if(NOT PF_DEV_LINK MATCHES "^(script|symlink)$")
  message(FATAL_ERROR "install.cmake: PF_DEV_LINK must be `script` or `symlink`, not `${PF_DEV_LINK}`")
endif()
# What `cargo rustc --release --lib --crate-type staticlib -- --print native-static-libs`
# printed for x86_64-unknown-linux-gnu (Debian 12, Rust 1.95; -lstdc++ since meshopt, whose
# meshoptimizer is C++, is linked in for the texture's simplification). Re-check after adding a
# dependency that links a system library.
if(NOT DEFINED PF_NATIVE_STATIC_LIBS)
  set(PF_NATIVE_STATIC_LIBS "-lstdc++ -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc")
endif()

get_filename_component(PREFIX "${PREFIX}" ABSOLUTE)
get_filename_component(CARGO_TARGET_DIR "${CARGO_TARGET_DIR}" ABSOLUTE)
get_filename_component(SOURCE_DIR "${SOURCE_DIR}" ABSOLUTE)
# cargo's output directory: `debug` for the dev profile, the profile's name otherwise.
if(PROFILE STREQUAL "dev")
  set(_out "${CARGO_TARGET_DIR}/debug")
else()
  set(_out "${CARGO_TARGET_DIR}/${PROFILE}")
endif()
set(_header "${SOURCE_DIR}/include/photofuse.h")
foreach(f "${_out}/libphotofuse.so" "${_out}/libphotofuse.a" "${_header}" "${SOURCE_DIR}/Cargo.toml")
  if(NOT EXISTS "${f}")
    message(FATAL_ERROR "install.cmake: ${f} does not exist (run `cargo build --profile ${PROFILE}` first?)")
  endif()
endforeach()

# --- versions: the crate's from Cargo.toml, the ABI's from the header --------------------
file(STRINGS "${SOURCE_DIR}/Cargo.toml" _lines REGEX "^(version|description) *= *\"")
set(PF_VERSION "")
set(PF_DESCRIPTION "")
foreach(l IN LISTS _lines)
  if(PF_VERSION STREQUAL "" AND l MATCHES "^version *= *\"([^\"]+)\"")
    set(PF_VERSION "${CMAKE_MATCH_1}")
  elseif(PF_DESCRIPTION STREQUAL "" AND l MATCHES "^description *= *\"([^\"]*)\"")
    set(PF_DESCRIPTION "${CMAKE_MATCH_1}")
  endif()
endforeach()
if(NOT PF_VERSION MATCHES "^[0-9]+\\.[0-9]+\\.[0-9]+")
  message(FATAL_ERROR "install.cmake: no `version = \"x.y.z\"` line in ${SOURCE_DIR}/Cargo.toml")
endif()
file(STRINGS "${_header}" _abi REGEX "^#define PF_ABI_VERSION [0-9]+")
file(STRINGS "${_header}" _hver REGEX "^#define PF_VERSION_STRING ")
if(NOT _abi MATCHES "^#define PF_ABI_VERSION ([0-9]+)")
  message(FATAL_ERROR "install.cmake: no `#define PF_ABI_VERSION N` in ${_header}")
endif()
set(PF_ABI_VERSION "${CMAKE_MATCH_1}")
if(NOT _hver MATCHES "\"${PF_VERSION}\"")
  message(FATAL_ERROR "install.cmake: ${_header} says ${_hver} but Cargo.toml says ${PF_VERSION}: "
    "the header is stale (PF_BLESS=1 cargo test --test c_header)")
endif()
set(_soname "libphotofuse.so.${PF_ABI_VERSION}")

# --- the existing SONAME, if any ----------------------------------------------------------
find_program(PF_READELF NAMES readelf llvm-readelf)
set(_have_soname FALSE)
if(PF_READELF)
  execute_process(COMMAND "${PF_READELF}" -d "${_out}/libphotofuse.so"
    OUTPUT_VARIABLE _dyn RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "install.cmake: readelf failed on ${_out}/libphotofuse.so")
  endif()
  if(_dyn MATCHES "\\(SONAME\\)[^\n]*\\[([^]]*)\\]")
    if(NOT CMAKE_MATCH_1 STREQUAL _soname)
      message(FATAL_ERROR "install.cmake: ${_out}/libphotofuse.so has SONAME ${CMAKE_MATCH_1}, "
        "expected ${_soname} (PF_ABI_VERSION ${PF_ABI_VERSION})")
    endif()
    set(_have_soname TRUE)
  endif()
else()
  message(WARNING "install.cmake: readelf not found; assuming the library has no SONAME")
endif()

# Pointer size, for the version file's architecture check (byte 4 of the ELF header).
file(READ "${_out}/libphotofuse.so" _elf_class OFFSET 4 LIMIT 1 HEX)
if(_elf_class STREQUAL "02")
  set(CMAKE_SIZEOF_VOID_P 8)
elseif(_elf_class STREQUAL "01")
  set(CMAKE_SIZEOF_VOID_P 4)
endif()

# --- stage the files ----------------------------------------------------------------------
set(_lib "${PREFIX}/lib")
set(_cmakedir "${_lib}/cmake/photofuse")
file(MAKE_DIRECTORY "${PREFIX}/include" "${_lib}" "${_cmakedir}" "${_lib}/pkgconfig")
# Replace, never write through, whatever a previous stage left (a symlink, a script).
file(REMOVE "${_lib}/libphotofuse.so" "${_lib}/${_soname}" "${_lib}/libphotofuse.a")

file(COPY_FILE "${_header}" "${PREFIX}/include/photofuse.h" ONLY_IF_DIFFERENT)
file(COPY_FILE "${_out}/libphotofuse.so" "${_lib}/${_soname}")
file(COPY_FILE "${_out}/libphotofuse.a" "${_lib}/libphotofuse.a")

if(NOT _have_soname)
  if(NOT DEFINED PF_PATCHELF)
    find_program(PF_PATCHELF patchelf)
  endif()
  if(PF_PATCHELF)
    execute_process(COMMAND "${PF_PATCHELF}" --set-soname "${_soname}" "${_lib}/${_soname}"
      RESULT_VARIABLE _rc)
    if(NOT _rc EQUAL 0)
      message(FATAL_ERROR "install.cmake: `patchelf --set-soname` failed on ${_lib}/${_soname}")
    endif()
    set(_have_soname TRUE)
    set(_how "SONAME ${_soname} set by patchelf")
  endif()
else()
  set(_how "SONAME ${_soname} set by the build")
endif()

if(_have_soname)
  file(CREATE_LINK "${_soname}" "${_lib}/libphotofuse.so" SYMBOLIC)
  set(PF_SONAME_PROPERTY "IMPORTED_SONAME \"${_soname}\"")
  set(PF_NEEDED "${_soname}")
  set(PF_SONAME_NOTE "${_how}; consumers record DT_NEEDED ${_soname}.")
elseif(PF_DEV_LINK STREQUAL "script")
  file(WRITE "${_lib}/libphotofuse.so"
    "/* GNU ld script: libphotofuse.so.${PF_ABI_VERSION} has no DT_SONAME; this makes -lphotofuse record it by that name. */\n"
    "INPUT(-l:${_soname})\n")
  set(PF_SONAME_PROPERTY "IMPORTED_NO_SONAME TRUE")
  set(PF_NEEDED "${_soname}")
  set(PF_SONAME_NOTE "No DT_SONAME: linked as -lphotofuse through the ld script lib/libphotofuse.so; consumers record DT_NEEDED ${_soname}.")
else()
  file(CREATE_LINK "${_soname}" "${_lib}/libphotofuse.so" SYMBOLIC)
  set(PF_SONAME_PROPERTY "IMPORTED_NO_SONAME TRUE")
  set(PF_NEEDED "libphotofuse.so")
  set(PF_SONAME_NOTE "No DT_SONAME: linked as -lphotofuse through the symlink lib/libphotofuse.so; consumers record DT_NEEDED libphotofuse.so.")
endif()

# Static link interface: -lpthread becomes Threads::Threads, -lc is the driver's.
set(PF_NATIVE_STATIC_LIBS_RAW "${PF_NATIVE_STATIC_LIBS}")
string(REGEX REPLACE "[ \t]+" ";" _native "${PF_NATIVE_STATIC_LIBS}")
set(_iface "")
foreach(flag IN LISTS _native)
  if(flag STREQUAL "")
    continue()
  elseif(flag STREQUAL "-lpthread")
    list(APPEND _iface "Threads::Threads")
  elseif(flag STREQUAL "-lc")
    # implicit
  elseif(flag MATCHES "^-l(.+)$")
    list(APPEND _iface "${CMAKE_MATCH_1}")
  else()
    list(APPEND _iface "${flag}")
  endif()
endforeach()
list(REMOVE_DUPLICATES _iface)
set(PF_STATIC_INTERFACE_LIBS "${_iface}")

include(CMakePackageConfigHelpers)
set(PF_INCLUDE_DIR include)
set(PF_LIB_DIR lib)
configure_package_config_file(
  "${CMAKE_CURRENT_LIST_DIR}/photofuseConfig.cmake.in"
  "${_cmakedir}/photofuseConfig.cmake"
  INSTALL_DESTINATION lib/cmake/photofuse
  INSTALL_PREFIX "${PREFIX}"
  PATH_VARS PF_INCLUDE_DIR PF_LIB_DIR)
write_basic_package_version_file("${_cmakedir}/photofuseConfigVersion.cmake"
  VERSION "${PF_VERSION}"
  COMPATIBILITY SameMinorVersion)

set(_private "${_native}")
list(REMOVE_ITEM _private "-lc" "")
list(JOIN _private " " PF_NATIVE_STATIC_LIBS)
configure_file("${CMAKE_CURRENT_LIST_DIR}/photofuse.pc.in" "${_lib}/pkgconfig/photofuse.pc" @ONLY)

message(STATUS "photofuse ${PF_VERSION} (ABI ${PF_ABI_VERSION}) staged in ${PREFIX}: ${PF_SONAME_NOTE}")
