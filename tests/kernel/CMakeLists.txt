# The drivers against a real kernel (vcan, softdog, vivid). Built with the
# other tests but not registered with CTest: the host kernel has none of
# these devices. tools/vm/kernel-tests.sh runs it inside a qemu VM.
add_executable(test_kernel_drivers test_kernel_drivers.cpp)
target_link_libraries(test_kernel_drivers PRIVATE sb_test_main sb::hal sb::camera sb::warnings)
