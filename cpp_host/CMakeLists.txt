# photofuse_host: a C++ host of photofuse's C ABI (through the staged CMake package), next
# to PCL and OpenCV, with the C/C++ side's tests.
#
#   cmake -DPREFIX=target/stage -DCARGO_TARGET_DIR=target -DPROFILE=release -DSOURCE_DIR=. -P cmake/install.cmake
#   cmake -S cpp_host -B target/cpp_host_shared -DCMAKE_PREFIX_PATH=$PWD/target/stage -DCMAKE_BUILD_TYPE=Release
#   cmake --build target/cpp_host_shared -j2 && ctest --test-dir target/cpp_host_shared --output-on-failure
#
# -DPF_LINK_STATIC=ON links every executable against libphotofuse.a instead of the .so.
cmake_minimum_required(VERSION 3.25)
# C as well as C++: PCL's config (through its MPI/HDF5 dependencies) needs both on Debian 12.
project(photofuse_host C CXX)

option(PF_LINK_STATIC "Link against photofuse::photofuse_static (libphotofuse.a)" OFF)
# AddressSanitizer + UndefinedBehaviorSanitizer on everything this project compiles (the host,
# its tests, the C consumer); the Rust library is linked as cargo built it. Run by
# cpp_host/run_sanitizers.sh, with the suppressions it documents.
option(PHOTOFUSE_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(PHOTOFUSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(photofuse CONFIG REQUIRED)
find_package(Threads REQUIRED)
# PCL 1.13's config on Debian 12 fails unless MPI has been looked for first.
find_package(MPI)
find_package(PCL 1.13 REQUIRED COMPONENTS common io kdtree registration)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs imgproc)

if(PF_LINK_STATIC)
  set(PF_LIB photofuse::photofuse_static)
else()
  set(PF_LIB photofuse::photofuse)
endif()
get_filename_component(PF_STAGE_PREFIX "${photofuse_DIR}/../../.." ABSOLUTE)
message(STATUS "photofuse ${photofuse_VERSION} (ABI ${photofuse_ABI_VERSION}) from ${PF_STAGE_PREFIX}, linking ${PF_LIB}")

set(PF_WARNINGS -Wall -Wextra)

# PCL, Eigen and OpenCV as system headers: their warnings are not ours.
add_library(pf_host_thirdparty INTERFACE)
target_include_directories(pf_host_thirdparty SYSTEM INTERFACE ${PCL_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(pf_host_thirdparty INTERFACE ${PCL_DEFINITIONS})
target_link_libraries(pf_host_thirdparty INTERFACE ${PCL_LIBRARIES} ${OpenCV_LIBS})

# The C++ wrapper over the C header.
add_library(photofuse_cpp INTERFACE)
target_include_directories(photofuse_cpp INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(photofuse_cpp INTERFACE ${PF_LIB})

# What main.cpp and the tests share: the comparison, the synthetic problem, files, cameras,
# colour projection.
add_library(photofuse_host_core STATIC src/cameras.cpp src/colorize.cpp src/compare.cpp src/synthetic.cpp)
target_include_directories(photofuse_host_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(photofuse_host_core PUBLIC photofuse_cpp pf_host_thirdparty)
# GCC 12 reports -Warray-bounds false positives inside Eigen's SSE packet loads as
# instantiated by PCL's TransformationEstimationSVDScale (Eigen::umeyama); not our code.
target_compile_options(photofuse_host_core PRIVATE ${PF_WARNINGS} -Wno-array-bounds)

add_executable(photofuse_host src/main.cpp)
target_link_libraries(photofuse_host PRIVATE photofuse_host_core)
target_compile_options(photofuse_host PRIVATE ${PF_WARNINGS})

# ---------------------------------------------------------------------------------------
enable_testing()
set(PF_TEST_DIR ${CMAKE_CURRENT_BINARY_DIR}/test_data)
file(MAKE_DIRECTORY ${PF_TEST_DIR})

# Header tests: the bare C header, strict flags, nothing else on the include path but it.
add_executable(header_c11 tests/header_c11.c)
set_target_properties(header_c11 PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(header_c11 PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(header_c11 PRIVATE ${PF_LIB})

add_executable(header_cxx17 tests/header_cxx17.cpp)
target_compile_options(header_cxx17 PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(header_cxx17 PRIVATE photofuse_cpp)

add_executable(double_include tests/double_include_a.cpp tests/double_include_b.cpp)
target_compile_options(double_include PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(double_include PRIVATE photofuse_cpp)

add_executable(abi_check tests/abi_check.cpp)
target_compile_options(abi_check PRIVATE -Wall -Wextra -Werror)
target_compile_definitions(abi_check PRIVATE PF_PACKAGE_VERSION="${photofuse_VERSION}"
                                             PF_PACKAGE_ABI_VERSION=${photofuse_ABI_VERSION})
target_link_libraries(abi_check PRIVATE photofuse_cpp)

add_executable(error_paths tests/error_paths.cpp)
target_compile_options(error_paths PRIVATE ${PF_WARNINGS} -Werror)
target_link_libraries(error_paths PRIVATE photofuse_cpp Threads::Threads)

# The C consumer of tests/consumer (which package_relocatable builds as an outside project), here
# built with this project's flags, so that the sanitizers and valgrind see a plain C caller.
add_executable(consumer_c tests/consumer/consumer.c)
set_target_properties(consumer_c PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_definitions(consumer_c PRIVATE PF_EXPECT_VERSION="${photofuse_VERSION}")
target_link_libraries(consumer_c PRIVATE ${PF_LIB} m)

foreach(t bridge_roundtrip gt_json e2e_registration cameras_colmap colorize_synthetic)
  add_executable(${t} tests/${t}.cpp)
  target_compile_options(${t} PRIVATE ${PF_WARNINGS})
  target_link_libraries(${t} PRIVATE photofuse_host_core)
endforeach()

foreach(t header_c11 header_cxx17 double_include abi_check error_paths consumer_c bridge_roundtrip gt_json
         cameras_colmap colorize_synthetic)
  add_test(NAME ${t} COMMAND ${t} WORKING_DIRECTORY ${PF_TEST_DIR})
  set_tests_properties(${t} PROPERTIES TIMEOUT 60)
endforeach()
add_test(NAME e2e_registration COMMAND e2e_registration WORKING_DIRECTORY ${PF_TEST_DIR})
set_tests_properties(e2e_registration PROPERTIES TIMEOUT 600)

# The CLI itself: usage, its own synthetic files, compare-icp with and without GT, failures.
# cmake/check_command.cmake runs what follows `--`, checks its exit code and regexes.
set(PF_CHECK ${CMAKE_COMMAND} -DWORKING_DIRECTORY=${PF_TEST_DIR})
set(PF_CHECK_SCRIPT -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_command.cmake -- $<TARGET_FILE:photofuse_host>)
add_test(NAME cli_usage COMMAND ${PF_CHECK} -DEXPECT_RC=2 "-DMATCH=photofuse_host compare-icp --source" ${PF_CHECK_SCRIPT})
add_test(NAME cli_make_synthetic COMMAND ${PF_CHECK} -DEXPECT_RC=0 "-DMATCH=wrote .*20000 target, 5000 source"
  ${PF_CHECK_SCRIPT} make-synthetic --out-dir . --prefix cli_40_ --rotation-deg 40)
add_test(NAME cli_make_synthetic_near COMMAND ${PF_CHECK} -DEXPECT_RC=0 "-DMATCH=wrote .*20000 target, 5000 source"
  ${PF_CHECK_SCRIPT} make-synthetic --out-dir . --prefix cli_near_ --rotation-deg 4 --scale 1 --translation 0.02 0 -0.01)
set_tests_properties(cli_make_synthetic cli_make_synthetic_near PROPERTIES FIXTURES_SETUP cli_data)
add_test(NAME cli_compare_icp COMMAND ${PF_CHECK} -DEXPECT_RC=0
  "-DMATCH=summary method=photofuse ok=1 .*rotation_deg=" "-DMATCH2=summary method=pcl .*time_s="
  ${PF_CHECK_SCRIPT} compare-icp --source cli_40_source.ply --target cli_40_target.ply --gt cli_40_gt.json)
add_test(NAME cli_compare_icp_no_coarse COMMAND ${PF_CHECK} -DEXPECT_RC=0
  "-DMATCH=photofuse [(]C ABI, from identity[)]" "-DMATCH2=summary method=photofuse ok=1 .*iterations=([1-9]|1[0-5]) "
  ${PF_CHECK_SCRIPT} compare-icp --source cli_near_source.ply --target cli_near_target.ply --no-coarse --max-iterations 15)
add_test(NAME cli_missing_file COMMAND ${PF_CHECK} -DEXPECT_RC=1 "-DMATCH=no_such[.]ply: cannot open"
  ${PF_CHECK_SCRIPT} compare-icp --source no_such.ply --target cli_40_target.ply)
add_test(NAME cli_bad_gt COMMAND ${PF_CHECK} -DEXPECT_RC=1 "-DMATCH=cli_40_source[.]ply: invalid JSON at byte"
  ${PF_CHECK_SCRIPT} compare-icp --source cli_40_source.ply --target cli_40_target.ply --gt cli_40_source.ply)
set_tests_properties(cli_compare_icp cli_compare_icp_no_coarse cli_missing_file cli_bad_gt
  PROPERTIES FIXTURES_REQUIRED cli_data TIMEOUT 600)

# The camera set: cameras_colmap writes a COLMAP model by hand (and a PLY of points inside
# every image); `photofuse_host cameras` reads them back, and fails on a missing folder.
set_tests_properties(cameras_colmap PROPERTIES FIXTURES_SETUP cameras_data)
add_test(NAME cli_cameras COMMAND ${PF_CHECK} -DEXPECT_RC=0
  "-DMATCH=^cameras_colmap_model: 3 cameras$"
  "-DMATCH2=^camera 1: sub dir/cam b[.]jpg 1024x768 focal=[(]900, 905[)] principal=[(]510, 390[.]5[)] distortion=none centre=[(].*[)] inside=27/27$"
  ${PF_CHECK_SCRIPT} cameras --in cameras_colmap_model --points cameras_points.ply)
add_test(NAME cli_cameras_no_points COMMAND ${PF_CHECK} -DEXPECT_RC=0
  "-DMATCH=^camera 0: cam_a[.]png 640x480 focal=[(]700, 690[)] principal=[(]322[.]5, 237[.]25[)] distortion=none centre=[(][^)]*[)]$"
  ${PF_CHECK_SCRIPT} cameras --in cameras_colmap_model)
add_test(NAME cli_cameras_missing COMMAND ${PF_CHECK} -DEXPECT_RC=1
  "-DMATCH=i/o error [(]status 200[)]: no_such_model: No such file"
  ${PF_CHECK_SCRIPT} cameras --in no_such_model)
set_tests_properties(cli_cameras cli_cameras_no_points PROPERTIES FIXTURES_REQUIRED cameras_data)

# Colour projection: colorize_synthetic leaves a mesh (a plane and an occluder above it), a
# COLMAP model and its photo; `photofuse_host colorize` colours them, and fails on a missing photo.
set_tests_properties(colorize_synthetic PROPERTIES FIXTURES_SETUP colorize_data)
add_test(NAME cli_colorize COMMAND ${PF_CHECK} -DEXPECT_RC=0
  "-DMATCH=^colorized 1762 vertices [(]3328 faces[)] from 1 photos: [0-9]+ seen, [0-9]+ unseen$"
  ${PF_CHECK_SCRIPT} colorize --mesh colorize_mesh.ply --cameras colorize_model --images colorize_images
  --out cli_colorize_out.ply)
add_test(NAME cli_colorize_missing_photo COMMAND ${PF_CHECK} -DEXPECT_RC=1
  "-DMATCH=no_such_dir/photo[.]png: cannot read the image [(]camera 0[)]"
  ${PF_CHECK_SCRIPT} colorize --mesh colorize_mesh.ply --cameras colorize_model --images no_such_dir
  --out cli_colorize_out.ply)
add_test(NAME cli_colorize_paper COMMAND ${PF_CHECK} -DEXPECT_RC=0
  "-DMATCH=correction paper: mean displacement [0-9.e+-]+ px"
  ${PF_CHECK_SCRIPT} colorize --mesh colorize_mesh.ply --cameras colorize_model --images colorize_images
  --correction paper --block 7 --search 4 --out cli_colorize_paper_out.ply)
add_test(NAME cli_colorize_bad_correction COMMAND ${PF_CHECK} -DEXPECT_RC=2
  "-DMATCH=--correction `sharpen`: expected off, paper or consensus"
  ${PF_CHECK_SCRIPT} colorize --mesh colorize_mesh.ply --cameras colorize_model --images colorize_images
  --correction sharpen --out cli_colorize_out.ply)
set_tests_properties(cli_colorize cli_colorize_missing_photo cli_colorize_paper cli_colorize_bad_correction
  PROPERTIES FIXTURES_REQUIRED colorize_data)

# How the executables reference libphotofuse: DT_NEEDED and RUNPATH (shared) or not at all (static).
add_test(NAME linkage COMMAND ${CMAKE_COMMAND}
  -DLINK_STATIC=${PF_LINK_STATIC} -DNEEDED=${photofuse_NEEDED} -DLIB_DIR=${PF_STAGE_PREFIX}/lib
  -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_linkage.cmake -- $<TARGET_FILE:photofuse_host> $<TARGET_FILE:header_c11>)

# The staged prefix works from a copy elsewhere, through CMake and through pkg-config.
add_test(NAME package_relocatable COMMAND ${CMAKE_COMMAND}
  -DSTAGE=${PF_STAGE_PREFIX} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/relocated
  -DCONSUMER=${CMAKE_CURRENT_SOURCE_DIR}/tests/consumer
  -DC_COMPILER=${CMAKE_C_COMPILER}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_relocatable.cmake)
set_tests_properties(package_relocatable PROPERTIES TIMEOUT 300)
