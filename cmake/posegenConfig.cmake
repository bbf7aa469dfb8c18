# find_package(posegen): the imported target posegen::core (the library, its headers under
# include/posegen, and what it links), from `cmake --install`. Its dependencies are Debian's
# packages that building posegen needs (scripts/setup.sh): libtorch, nlohmann-json, Cairo, giflib, zlib.
include(CMakeFindDependencyMacro)
find_dependency(Torch)
find_dependency(nlohmann_json)
find_dependency(PkgConfig)
if(NOT TARGET PkgConfig::CAIRO)
  pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
endif()
find_dependency(GIF)
find_dependency(ZLIB)
include(${CMAKE_CURRENT_LIST_DIR}/posegenTargets.cmake)
