# crmgen.cmake: add crmgen's generated flight code and its C runtime to a CMake firmware build.
#
#   include(path/to/firmware/crmgen.cmake)
#   crmgen_add_library(flight_control
#       GEN_DIR     ${CMAKE_SOURCE_DIR}/build/gen      # what `crmgen codegen DESIGN -o DIR` wrote
#       RUNTIME_DIR ${CMAKE_SOURCE_DIR}/c_runtime)     # optional: codegen copies the runtime into GEN_DIR
#   target_link_libraries(my_firmware PRIVATE flight_control)
#
# The target is a static library of the C sources that GEN_DIR/manifest.json lists: the generated modules and
# the runtime source of their back-end only (crm_runtime_float32.c or crm_runtime_fixed.c), so a fixed-point
# image holds no float code and needs no float helper of libgcc, with or without --gc-sections. A listed
# file that is not in GEN_DIR is taken from RUNTIME_DIR. They are compiled as C99 with the firmware's own
# CPU and optimisation flags plus -ffp-contract=off (GCC, Clang): no fused multiply-adds, the assumption
# under which the float32 flight code matches its host build bit for bit. The float32 runtime refuses to
# compile under -ffast-math (-Ofast) and -ffinite-math-only: in a firmware built with them, add
# target_compile_options(<target> PRIVATE -fno-fast-math) (firmware/README.md, "Compiler flags"). Its include
# directories are PUBLIC: the firmware includes <prefix>.h. CMake re-configures when codegen rewrites the
# manifest. Requires CMake 3.19 (string(JSON)).

cmake_minimum_required(VERSION 3.19)

function(crmgen_add_library target)
    cmake_parse_arguments(ARG "" "GEN_DIR;RUNTIME_DIR" "" ${ARGN})
    if(NOT ARG_GEN_DIR)
        message(FATAL_ERROR "crmgen_add_library(${target}): GEN_DIR is required")
    endif()
    set(manifest_path "${ARG_GEN_DIR}/manifest.json")
    if(NOT EXISTS "${manifest_path}")
        message(FATAL_ERROR "crmgen_add_library(${target}): ${manifest_path} not found: run crmgen codegen first")
    endif()
    file(READ "${manifest_path}" manifest)
    string(JSON schema ERROR_VARIABLE schema_error GET "${manifest}" manifest_schema)
    if(NOT schema STREQUAL "3")
        message(FATAL_ERROR "crmgen_add_library(${target}): ${manifest_path}: manifest_schema ${schema}, "
                            "this fragment reads 3 (regenerate with crmgen codegen)")
    endif()
    string(JSON runtime_abi GET "${manifest}" runtime_abi)
    string(JSON n_files LENGTH "${manifest}" files)
    set(sources "")
    set(includes "${ARG_GEN_DIR}")
    math(EXPR last "${n_files} - 1")
    foreach(i RANGE 0 ${last})
        string(JSON path GET "${manifest}" files ${i} path)
        # codegen copies its back-end's runtime files beside the modules: that copy wins, so the code builds
        # against the runtime it was generated with
        if(EXISTS "${ARG_GEN_DIR}/${path}")
            set(file "${ARG_GEN_DIR}/${path}")
        elseif(ARG_RUNTIME_DIR AND EXISTS "${ARG_RUNTIME_DIR}/${path}")
            set(file "${ARG_RUNTIME_DIR}/${path}")
            list(APPEND includes "${ARG_RUNTIME_DIR}")
        else()
            message(FATAL_ERROR "crmgen_add_library(${target}): ${manifest_path} lists ${path}, which is not in "
                                "${ARG_GEN_DIR} (nor in RUNTIME_DIR)")
        endif()
        if(path MATCHES "\\.c$")
            list(APPEND sources "${file}")
        endif()
    endforeach()
    if(NOT sources)
        message(FATAL_ERROR "crmgen_add_library(${target}): ${manifest_path} lists no C source")
    endif()
    list(REMOVE_DUPLICATES includes)
    add_library(${target} STATIC ${sources})
    target_include_directories(${target} PUBLIC ${includes})
    set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    target_compile_options(${target} PRIVATE $<$<C_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${manifest_path}")
    message(STATUS "crmgen: ${target} from ${ARG_GEN_DIR} (runtime ABI ${runtime_abi}): ${sources}")
endfunction()
