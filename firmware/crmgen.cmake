# crmgen.cmake: add crmgen's generated flight code and its C runtime to a CMake firmware build.
#
#   include(path/to/firmware/crmgen.cmake)
#   crmgen_add_library(flight_control
#       GEN_DIR     ${CMAKE_SOURCE_DIR}/build/gen      # what `crmgen codegen DESIGN -o DIR` wrote
#       RUNTIME_DIR ${CMAKE_SOURCE_DIR}/c_runtime)     # optional: codegen copies the runtime into GEN_DIR
#   target_link_libraries(my_firmware PRIVATE flight_control)
#
# The target is a static library of the C sources that GEN_DIR/manifest.json lists, compiled as C99 with
# the firmware's own CPU and optimisation flags plus -ffp-contract=off (GCC, Clang): no fused multiply-adds,
# the assumption under which the float32 flight code matches its host build bit for bit. Its include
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
    set(has_runtime OFF)
    math(EXPR last "${n_files} - 1")
    foreach(i RANGE 0 ${last})
        string(JSON path GET "${manifest}" files ${i} path)
        if(path MATCHES "\\.c$")
            list(APPEND sources "${ARG_GEN_DIR}/${path}")
        endif()
        if(path STREQUAL "crm_runtime.c")
            set(has_runtime ON)
        endif()
    endforeach()
    set(includes "${ARG_GEN_DIR}")
    if(NOT has_runtime)
        if(NOT ARG_RUNTIME_DIR)
            message(FATAL_ERROR "crmgen_add_library(${target}): the manifest lists no crm_runtime.c; give RUNTIME_DIR")
        endif()
        list(APPEND sources "${ARG_RUNTIME_DIR}/crm_runtime.c")
        list(APPEND includes "${ARG_RUNTIME_DIR}")
    endif()
    add_library(${target} STATIC ${sources})
    target_include_directories(${target} PUBLIC ${includes})
    set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
    target_compile_options(${target} PRIVATE $<$<C_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${manifest_path}")
    message(STATUS "crmgen: ${target} from ${ARG_GEN_DIR} (runtime ABI ${runtime_abi}): ${sources}")
endfunction()
