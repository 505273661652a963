# The native executor: header-only C++17 on Eigen in hqp/executors/native/src/,
# one nanobind binding file, built by scikit-build-core at pip install.
cmake_minimum_required(VERSION 3.18...3.31)
project(hqp_native LANGUAGES NONE)

# A missing compiler is the one failure a user can meet here: say what to install.
include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(FATAL_ERROR
    "hqp needs a C++17 compiler to build its native executor, and none was found.\n"
    "Install one and run pip again: Debian/Ubuntu `sudo apt install g++`, "
    "Fedora `sudo dnf install gcc-c++`, macOS `xcode-select --install`, "
    "Windows the Visual Studio Build Tools (C++ workload). "
    "A compiler elsewhere on the machine can be named with CXX=/path/to/c++.")
endif()
enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

if(NOT SKBUILD)
  message(WARNING "Build hqp with pip (pip install -e .), which runs scikit-build-core.")
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)

# nanobind's CMake package and Eigen's (from the cmeel-eigen wheel, under
# <site-packages>/cmeel.prefix) live in the build environment.
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT
                COMMAND_ERROR_IS_FATAL ANY)
execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE HQP_CMEEL_PREFIXES
                COMMAND_ERROR_IS_FATAL ANY)
if(NOT WIN32)
  string(REPLACE ":" ";" HQP_CMEEL_PREFIXES "${HQP_CMEEL_PREFIXES}")
endif()
list(APPEND CMAKE_PREFIX_PATH ${HQP_CMEEL_PREFIXES})
find_package(nanobind CONFIG REQUIRED)
find_package(Eigen3 3.4 CONFIG REQUIRED NO_MODULE)

set(HQP_SRC "${CMAKE_CURRENT_SOURCE_DIR}/hqp/executors/native/src")
nanobind_add_module(_core NB_STATIC "${HQP_SRC}/bindings.cpp")
target_include_directories(_core PRIVATE "${HQP_SRC}")
target_link_libraries(_core PRIVATE Eigen3::Eigen)
# -O2 (not CMake's Release -O3): as fast here and quicker to compile on small machines.
if(NOT MSVC)
  target_compile_options(_core PRIVATE -O2)
endif()
install(TARGETS _core LIBRARY DESTINATION hqp/executors/native)

# The kinematics and built-in task rows (src/kinematics.cpp): pinocchio used
# header-only, its headers (and Boost's) from the pin wheels of the build
# environment; no pinocchio library is linked, so the runtime's pin may be
# any 3.x (the model is handed over as data). A module of its own, so that
# the cascade's module does not recompile pinocchio's headers.
find_path(HQP_PINOCCHIO_INCLUDE pinocchio/multibody/model.hpp
          PATHS ${HQP_CMEEL_PREFIXES} PATH_SUFFIXES include NO_DEFAULT_PATH)
find_path(HQP_BOOST_INCLUDE boost/variant.hpp
          PATHS ${HQP_CMEEL_PREFIXES} PATH_SUFFIXES include NO_DEFAULT_PATH)
if(NOT HQP_PINOCCHIO_INCLUDE OR NOT HQP_BOOST_INCLUDE)
  message(FATAL_ERROR
    "pinocchio's or Boost's C++ headers were not found under ${HQP_CMEEL_PREFIXES}: "
    "the build needs the `pin` wheel (pip installs it from pyproject.toml's "
    "build-system requires; with --no-build-isolation install `pin` first).")
endif()
nanobind_add_module(_kinematics NB_STATIC "${HQP_SRC}/kinematics.cpp")
target_include_directories(_kinematics PRIVATE "${HQP_SRC}")
target_include_directories(_kinematics SYSTEM PRIVATE "${HQP_PINOCCHIO_INCLUDE}"
                           "${HQP_BOOST_INCLUDE}")
# pinocchio's own interface definitions (pinocchio::pinocchio_headers), without
# PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION: every template is instantiated here.
target_compile_definitions(_kinematics PRIVATE BOOST_MPL_LIMIT_LIST_SIZE=30
                           BOOST_MPL_LIMIT_VECTOR_SIZE=30)
target_link_libraries(_kinematics PRIVATE Eigen3::Eigen)
if(NOT MSVC)
  target_compile_options(_kinematics PRIVATE -O2)
endif()
install(TARGETS _kinematics LIBRARY DESTINATION hqp/executors/native)

# The self-collision rows on coal (src/collision.cpp): coal is a compiled
# library of the pin wheels (libcoal.so, its soname without a version), so
# this one part is linked to it, in a shared library of its own that the
# kinematics module opens (dlopen) only after Python has checked that the
# runtime coal is the version recorded here (HQP_COAL_VERSION); the rest of
# the native core never depends on libcoal.
find_path(HQP_COAL_INCLUDE coal/distance.h
          PATHS ${HQP_CMEEL_PREFIXES} PATH_SUFFIXES include NO_DEFAULT_PATH)
find_library(HQP_COAL_LIBRARY NAMES coal
             PATHS ${HQP_CMEEL_PREFIXES} PATH_SUFFIXES lib NO_DEFAULT_PATH)
if(NOT HQP_COAL_INCLUDE OR NOT HQP_COAL_LIBRARY)
  message(FATAL_ERROR
    "coal's C++ headers or library (libcoal) were not found under ${HQP_CMEEL_PREFIXES}: "
    "the build needs the `pin` wheel, which brings the `libcoal` wheel (with "
    "--no-build-isolation install `pin` first).")
endif()
file(STRINGS "${HQP_COAL_INCLUDE}/coal/config.hh" HQP_COAL_VERSION_LINE
     REGEX "define COAL_VERSION \"")
string(REGEX REPLACE ".*COAL_VERSION \"([^\"]*)\".*" "\\1" HQP_COAL_VERSION
       "${HQP_COAL_VERSION_LINE}")
get_filename_component(HQP_COAL_LIBDIR "${HQP_COAL_LIBRARY}" DIRECTORY)
message(STATUS "hqp: self-collision rows on coal ${HQP_COAL_VERSION} (${HQP_COAL_LIBRARY})")
add_library(hqp_collision SHARED "${HQP_SRC}/collision.cpp")
target_include_directories(hqp_collision PRIVATE "${HQP_SRC}")
target_include_directories(hqp_collision SYSTEM PRIVATE "${HQP_COAL_INCLUDE}"
                           "${HQP_BOOST_INCLUDE}")
target_link_libraries(hqp_collision PRIVATE Eigen3::Eigen "${HQP_COAL_LIBRARY}")
set_target_properties(hqp_collision PROPERTIES
  CXX_VISIBILITY_PRESET hidden
  # installed in <site-packages>/hqp/executors/native, libcoal in <site-packages>/cmeel.prefix/lib
  INSTALL_RPATH "$ORIGIN/../../../cmeel.prefix/lib"
  BUILD_RPATH "${HQP_COAL_LIBDIR}")
if(NOT MSVC)
  target_compile_options(hqp_collision PRIVATE -O2)
  target_link_options(hqp_collision PRIVATE "-Wl,-rpath-link,${HQP_COAL_LIBDIR}")
endif()
target_compile_definitions(_kinematics PRIVATE HQP_COAL_VERSION="${HQP_COAL_VERSION}")
target_link_libraries(_kinematics PRIVATE ${CMAKE_DL_LIBS})
install(TARGETS hqp_collision LIBRARY DESTINATION hqp/executors/native)
