# Toolchain file: bare-metal Cortex-M0+ (ARMv6-M, no FPU: the fixed-point back-end), arm-none-eabi-gcc with
# newlib-nano. Use with -DFW_LD_SCRIPT=cortex_m0plus.ld.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(CMAKE_C_FLAGS_INIT "-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft -ffunction-sections -fdata-sections")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-nostartfiles -specs=nano.specs -Wl,--gc-sections -Wl,--no-warn-rwx-segments")
