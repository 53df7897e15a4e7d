# PCL is used here only, and only in cloud_ops.cc; the public headers speak Stria types.
# Debian's PCLConfig always loads VTK, whose MPI target needs the C language enabled (else the configure fails
# with "VTK::mpi ... MPI::MPI_C but the target was not found"). Only the PCL libraries used are linked (not
# ${PCL_LIBRARIES}, which drags in all of VTK); io and surface are not used (PCD is written directly).
enable_language(C)
find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree search features filters registration)

stria_add_library(fuse
  SRCS cloud_ops.cc fuse.cc mesh_export.cc tsdf.cc
  PUBLIC_LINK_LIBS stria_geometry stria_util Eigen3::Eigen opencv_core
  PRIVATE_LINK_LIBS pcl_common pcl_kdtree pcl_search pcl_features pcl_filters pcl_registration
                    OpenMP::OpenMP_CXX)
# PCL's headers are the system's: keep their warnings out of -Werror.
target_include_directories(stria_fuse SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
# GCC 12 reports a false -Warray-bounds inside Eigen's SSE cross product as PCL's normal estimation inlines it.
set_source_files_properties(cloud_ops.cc PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)

# Turntable scenes from the simulated rig, for the tests and the benchmark.
if(STRIA_BUILD_TESTS OR STRIA_BUILD_BENCHMARKS)
  stria_add_library(fuse_testing SRCS fuse_test_scene.cc PUBLIC_LINK_LIBS stria_fuse stria_sim stria_geometry)
  stria_test_code_defaults(stria_fuse_testing)
endif()
stria_add_test(MODULE fuse NAME fuse_test SRCS fuse_test.cc LINK_LIBS stria_fuse_testing stria_fuse SLOW)
stria_add_test(MODULE fuse NAME register_test SRCS register_test.cc LINK_LIBS stria_fuse_testing stria_fuse)
stria_add_test(MODULE fuse NAME tsdf_test SRCS tsdf_test.cc LINK_LIBS stria_fuse)
