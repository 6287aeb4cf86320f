# Example firmware build with crmgen.cmake: the PIL image of firmware/image.mk, built by CMake instead.
#   cmake -S firmware/cmake -B build/fw/cmake-float32 -DCMAKE_TOOLCHAIN_FILE=firmware/cmake/arm-none-eabi-m4.cmake \
#         -DCRMGEN_GEN_DIR=$PWD/build/fw/gen-float32 -DFW_GLUE_DIR=$PWD/build/fw/glue-float32
#   cmake --build build/fw/cmake-float32
# The Cortex-M0+ image of the fixed-point back-end: -DCMAKE_TOOLCHAIN_FILE=firmware/cmake/arm-none-eabi-m0plus.cmake
# -DFW_LD_SCRIPT=cortex_m0plus.ld with the gen-fixed and glue-fixed directories. The link map is pil_image.map.
cmake_minimum_required(VERSION 3.19)
project(crmgen_pil_example C)

set(CRMGEN_GEN_DIR "" CACHE PATH "directory written by crmgen codegen")
set(FW_GLUE_DIR "" CACHE PATH "directory of fw_axes.h (firmware/tools/fw_axes.py)")
set(FW_LD_SCRIPT "mps2_an386.ld" CACHE STRING "linker script of firmware/ld/")
set(FW "${CMAKE_CURRENT_LIST_DIR}/..")

include(${FW}/crmgen.cmake)
crmgen_add_library(flight_control GEN_DIR ${CRMGEN_GEN_DIR} RUNTIME_DIR ${FW}/../c_runtime)
target_compile_options(flight_control PRIVATE -Os)

add_executable(pil_image
    ${FW}/src/startup.c ${FW}/src/semihost.c ${FW}/src/fw_loop.c ${FW}/src/fw_text.c ${FW}/src/fw_window.c
    ${FW}/src/pil_core.c ${FW}/src/pil_main.c)
set_target_properties(pil_image PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF SUFFIX ".elf")
target_include_directories(pil_image PRIVATE ${FW}/src ${FW_GLUE_DIR})
target_compile_options(pil_image PRIVATE -Os -ffp-contract=off -Wall -Wextra -Werror -pedantic -Wconversion
                       -Wdouble-promotion -Wshadow)
target_link_libraries(pil_image PRIVATE flight_control m)
target_link_options(pil_image PRIVATE -L${FW}/ld -T${FW}/ld/${FW_LD_SCRIPT} -Wl,-Map=${CMAKE_BINARY_DIR}/pil_image.map)
set_property(TARGET pil_image APPEND PROPERTY LINK_DEPENDS ${FW}/ld/${FW_LD_SCRIPT} ${FW}/ld/sections.ld)
