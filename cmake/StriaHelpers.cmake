# Helpers for Stria's targets: one library per module, tests beside the code.
#
#   stria_add_library(NAME SRCS a.cc b.cc PUBLIC_LINK_LIBS ... PRIVATE_LINK_LIBS ...)
#     builds the static library stria_<NAME> from src/<NAME>; headers are included as "<module>/<file>.h".
#   stria_add_test(MODULE NAME SRCS a_test.cc LINK_LIBS ... [RELEASE_ONLY] [SLOW])
#     builds a GoogleTest binary and registers it with CTest as <MODULE>/<NAME>. RELEASE_ONLY leaves the test out
#     of sanitizer builds (STRIA_SANITIZE): for accuracy suites whose full-size scans take many minutes there and
#     whose code runs under the sanitizers in smaller tests; the CMakeLists line that sets it says which. SLOW
#     (a minute or more under the sanitizers) makes `ctest -j` start the test first, so a fresh build's run does
#     not end with one long test alone on a core.

set(STRIA_WARNING_FLAGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align
    -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # Clang's -Wdouble-promotion also flags every exact float -> double initialisation and argument (double d = f;);
  # GCC's, in the Release pass, keeps the check's purpose: float arithmetic silently done in double.
  list(APPEND STRIA_WARNING_FLAGS -Wno-double-promotion)
endif()

# Clang's OpenMP-aware interprocedural pass (openmp-opt) is for offloading to GPUs; on the host code of the
# -fopenmp files it spent 36 s of the 95 s that fuse/cloud_ops.cc took to compile in the sanitizer pass (Clang 14,
# -ftime-trace); without it that file compiled in 52 s. Left out where the compiler does not know the option.
set(STRIA_CODEGEN_FLAGS "")
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag("-mllvm -openmp-opt-disable" STRIA_HAVE_OPENMP_OPT_DISABLE)
  if(STRIA_HAVE_OPENMP_OPT_DISABLE)
    set(STRIA_CODEGEN_FLAGS "SHELL:-mllvm -openmp-opt-disable")
  endif()
endif()
if(STRIA_WERROR)
  list(APPEND STRIA_WARNING_FLAGS -Werror)
endif()

set(STRIA_SANITIZE_FLAGS "")
if(STRIA_SANITIZE)
  set(STRIA_SANITIZE_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
endif()

function(stria_target_defaults target)
  target_compile_options(${target} PRIVATE ${STRIA_WARNING_FLAGS} ${STRIA_CODEGEN_FLAGS} ${STRIA_SANITIZE_FLAGS})
  if(STRIA_SANITIZE)
    target_link_options(${target} PRIVATE ${STRIA_SANITIZE_FLAGS})
    # Under __SANITIZE_ADDRESS__ Eigen stops trusting malloc's 16-byte alignment and allocates with its own
    # offset (handmade_aligned_malloc), while Debian's libceres.a, built without the sanitizer, frees with plain
    # free(). When the linker merges the two inline copies (at -O1 it keeps Eigen's resize out of line) a matrix
    # allocated on one side is freed on the other: ASan's "bad-free" inside ceres::Covariance, seen in
    # calib/calibrate_test. malloc, ASan's included, aligns to 16 bytes on x86-64, so Eigen may use it as is.
    target_compile_definitions(${target} PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
  endif()
endfunction()

# Test code asks whether it runs under the sanitizers (util/test_util.h kSanitizedBuild, which may shrink a test
# there) through STRIA_SANITIZED_BUILD: GCC defines __SANITIZE_ADDRESS__, Clang does not.
function(stria_test_code_defaults target)
  if(STRIA_SANITIZE)
    target_compile_definitions(${target} PRIVATE STRIA_SANITIZED_BUILD=1)
  endif()
endfunction()

function(stria_add_library NAME)
  cmake_parse_arguments(ARG "" "" "SRCS;PUBLIC_LINK_LIBS;PRIVATE_LINK_LIBS" ${ARGN})
  add_library(stria_${NAME} STATIC ${ARG_SRCS})
  target_include_directories(stria_${NAME} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(stria_${NAME} PUBLIC ${ARG_PUBLIC_LINK_LIBS} PRIVATE ${ARG_PRIVATE_LINK_LIBS})
  stria_target_defaults(stria_${NAME})
endfunction()

function(stria_add_test)
  if(NOT STRIA_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "RELEASE_ONLY;SLOW" "MODULE;NAME" "SRCS;LINK_LIBS" ${ARGN})
  if(ARG_RELEASE_ONLY AND STRIA_SANITIZE)
    return()
  endif()
  set(target test_${ARG_MODULE}_${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_LINK_LIBS} stria_test_main GTest::gtest GTest::gmock)
  stria_target_defaults(${target})
  stria_test_code_defaults(${target})
  if(STRIA_SANITIZE)
    # The sanitizer runtime's leak checker sometimes crashes at exit after every check passed
    # (tools/run-sanitized-test says when it reruns, and why).
    add_test(NAME ${ARG_MODULE}/${ARG_NAME} COMMAND ${PROJECT_SOURCE_DIR}/tools/run-sanitized-test $<TARGET_FILE:${target}>)
  else()
    add_test(NAME ${ARG_MODULE}/${ARG_NAME} COMMAND ${target})
  endif()
  set_tests_properties(${ARG_MODULE}/${ARG_NAME} PROPERTIES
      ENVIRONMENT "STRIA_SOURCE_DIR=${PROJECT_SOURCE_DIR};STRIA_BINARY_DIR=${PROJECT_BINARY_DIR}")
  if(ARG_SLOW)
    set_tests_properties(${ARG_MODULE}/${ARG_NAME} PROPERTIES COST 1000)
  endif()
endfunction()
